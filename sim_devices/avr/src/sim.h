/*
 * Nightstand simavr harness: shared state of the simulated board and its peripheral models.
 *
 * Everything runs on one thread: the main loop advances the AVR core in short slices, and
 * between slices services the UART pty and the control socket and sleeps to stay paced to
 * real time.  simavr's IRQ and cycle-timer machinery is not thread-safe, so no model is ever
 * touched from another thread.
 */
#ifndef NS_SIM_H
#define NS_SIM_H

#include <stdint.h>
#include <poll.h>
#include <stddef.h>
#include <stdio.h>

#include "sim_avr.h"
#include "sim_irq.h"

#include "ns_pins.h"
#include "ns_frame.h" /* the firmware's own frame receiver, for the bridge's timing */

typedef struct sbuf { char *p; size_t len, cap; } sbuf_t;

enum board_kind { BOARD_NIGHTSTAND = 1, BOARD_BEDSENSE = 2 };

/* ---- pin edge monitor (servo pulses, PWM duty, plain levels) ------------------------------ */
typedef struct pin_monitor {
    struct sim *sim;
    const char *name;
    int is_servo;
    avr_irq_t *irq;
    int level;             /* current level seen on the pin */
    int valid_rise;        /* a rising edge was seen since the last reset */
    uint64_t last_rise;    /* cycle of the last rising edge */
    uint64_t last_fall;    /* cycle of the last falling edge */
    uint64_t last_edge;
    uint64_t width;        /* last complete high time, cycles */
    uint64_t period;       /* last rise-to-rise time, cycles */
    uint64_t pulses;       /* complete high pulses seen */
    uint64_t edges;
    /* servo statistics: deviation of a pulse from the one before it, when they are meant to be
     * equal (the difference is below the steady threshold) */
    double jitter_max_us;
    double jitter_uart_max_us; /* the same, only pulses that overlapped UART activity */
    uint64_t steady_pulses;
    uint64_t width_changes;
} pin_monitor_t;

/* ---- Nunchuck TWI slave ------------------------------------------------------------------- */
enum nunchuck_state { NUNCHUCK_UNPLUGGED = 0, NUNCHUCK_UNINITIALISED, NUNCHUCK_OK };

typedef struct nunchuck {
    avr_irq_t *irq; /* [TWI_IRQ_INPUT] to the AVR, [TWI_IRQ_OUTPUT] from it */
    int state;
    int init_f0_seen;   /* F0 55 written since plugged */
    uint8_t regs[256];  /* register file; 0..5 the report, 0xFA.. the id */
    uint8_t latched[6]; /* report latched by the last write of the read pointer */
    int selected;       /* addressed in the current transaction (0, or the 8-bit address) */
    int write_index;    /* bytes written in this transaction */
    uint8_t write_reg;  /* register address written first */
    uint8_t ptr;        /* read pointer */
    /* the report fields, set from outside */
    int joy_x, joy_y, accel_x, accel_y, accel_z, c, z;
    /* counters */
    uint64_t starts, naks, reads, bytes_read, writes, inits;
} nunchuck_t;

/* ---- HX711 load-cell ADCs (bedsense) ------------------------------------------------------ */
typedef struct hx711_cell {
    struct sim *sim;
    int index;
    int32_t value_a;      /* channel A, gain 128 (24-bit signed), set from outside */
    int32_t value_b;      /* channel B, gain 32 */
    int missing;          /* DOUT stuck high, never converts */
    int32_t offset_us;    /* desync: conversions shifted by this much */
    int ready;            /* a conversion is waiting (DOUT low) */
    int shifting;         /* a read of this cell is in progress */
    uint32_t shift_reg;   /* the 24 bits being shifted out */
    int bit_count;        /* rising edges in the current read */
    int gain_pulses;      /* 25, 26 or 27: selects the next conversion's input and gain */
    int dout;             /* level driven on DOUT */
    uint64_t conversions, reads, overwritten, last_read_pulses, bad_reads;
    int32_t last_value_out;
    uint64_t next_conv;   /* cycle of the next conversion */
} hx711_cell_t;

typedef struct hx711_bank {
    hx711_cell_t cell[NS_HX_CELLS];
    int sck;              /* level of the shared PD_SCK */
    int rate;             /* RATE pin: 1 = 80 SPS */
    int powered_down;
    uint64_t sck_rise;
    uint64_t pulses;      /* all rising edges on PD_SCK */
    uint64_t power_downs;
    uint64_t settle_until; /* cycle at which the first conversion after power-up/rate change ends */
    avr_irq_t *sck_irq, *rate_irq;
} hx711_bank_t;

/* ---- inputs driven from outside (limit switches, HX711 DOUT) ------------------------------ */
typedef struct driven_port {
    char name;
    uint8_t mask;   /* pins driven by a model */
    uint8_t value;
} driven_port_t;

/* ---- UART0 <-> pty bridge ------------------------------------------------------------------ */
#define BRIDGE_QUEUE 65536
typedef struct byte_queue {
    uint8_t buf[BRIDGE_QUEUE];
    uint32_t head, tail; /* head: next to read, tail: next to write (free-running) */
} byte_queue_t;

#define FRAME_LOG 512
typedef struct frame_timing {
    uint8_t seq, msg_id;
    uint64_t rx_end;     /* cycle at which the command frame's last byte was received */
    uint64_t ack_start;  /* cycle at which the first byte of its ACK was written to UDR0 */
    uint64_t first_tx;   /* cycle of the first byte of any kind written after the command */
} frame_timing_t;

typedef struct frame_scan {
    ns_rx_t rx; /* the firmware's own receiver (firmware/common/ns_frame.c) */
    int len;    /* bytes since the last delimiter */
    uint64_t start_cycle; /* cycle of the first byte after the previous frame, 0 = none yet */
    int have_start;
} frame_scan_t;

typedef struct uart_bridge {
    struct sim *sim;
    int master;           /* pty master fd */
    char slave_name[128];
    char link[512];
    int host_connected;
    byte_queue_t to_avr, to_host;
    avr_irq_t *irq;       /* [0] bytes from the AVR, [1] bytes into the AVR */
    int inject_armed;
    uint64_t rx_bytes;    /* bytes delivered into the AVR */
    uint64_t tx_bytes;    /* bytes the AVR wrote to UDR0 */
    uint64_t rx_dropped_disabled;   /* bytes that arrived while RXEN0 was off (lost, as on HW) */
    uint64_t tx_dropped_no_host;    /* AVR output while no host had the port open */
    uint64_t tx_dropped_overflow;
    uint64_t rx_hw_overrun_risk;    /* bytes injected while >= 2 earlier ones were unread */
    uint64_t udr_reads;
    uint64_t last_activity;         /* cycle of the last byte in either direction */
    struct avr_uart_t *uart0;
    void (*orig_write[2])(struct avr_t *, avr_io_addr_t, uint8_t, void *); /* UCSR0A, UCSR0C */
    void *orig_write_param[2];
    /* wrapped UDR0 read handler (to count reads by the firmware) */
    void *orig_read_param;
    uint8_t (*orig_read)(struct avr_t *, avr_io_addr_t, void *);
    /* measurement: command frame -> ACK latency */
    frame_scan_t scan_in, scan_out;
    struct { int valid; uint8_t msg_id; uint64_t rx_end, first_tx; } pending[256];
    int await_first_tx;  /* a command was received and nothing has been written since */
    uint8_t await_seq;
    frame_timing_t log[FRAME_LOG];
    uint64_t log_count;
    uint64_t frames_in, frames_out, hellos_out, acks_out, bad_in, bad_out;
} uart_bridge_t;

/* ---- the whole simulated board --------------------------------------------------------------- */
typedef struct sim {
    avr_t *avr;
    int board;
    uint32_t f_cpu;
    double speed;          /* 1.0 = real time; 0 = as fast as possible */
    char mcu_source[24];   /* where the MCU name came from */
    uart_bridge_t uart;
    nunchuck_t nunchuck;
    hx711_bank_t hx;
    pin_monitor_t servo[1 + NS_MAX_TRAYS];
    pin_monitor_t lift_pwm, light, led, lift_in1, lift_in2;
    int limit_top_closed, limit_bottom_closed;
    int ir_mv;
    driven_port_t ports[3]; /* B, C, D */
    struct avr_extint_t *extint; /* simavr's INTn module: its level polling follows EIMSK */
    /* resets */
    int reset_seen;        /* set by the reset hook, handled by the main loop */
    uint64_t resets, watchdog_resets, external_resets;
    int external_reset_requested;
    uint64_t last_reset_cycle;
    /* pacing */
    double max_lag_ms, last_lag_ms;
    uint64_t slips;
    double rate_measured;   /* simulated seconds per wall second over the last second */
    uint64_t ready_cycle, ready_wall_ns; /* at the ready line: the run's totals count from here */
    double ready_cpu_s;
    int stop;
} sim_t;

/* harness.c */
double sim_cycles_to_us(sim_t *s, uint64_t cycles);
uint64_t sim_us_to_cycles(sim_t *s, double us);
const char *sim_cpu_state(sim_t *s);
void sim_request_external_reset(sim_t *s);
/* since the ready line: AVR seconds, wall seconds and this process's CPU seconds */
void sim_run_totals(sim_t *s, double *avr_s, double *wall_s, double *cpu_s);
void drive_input(sim_t *s, char port, int bit, int level, int driven);
void redrive_inputs(sim_t *s);

/* elf_flash.c */
int load_flash_segments(avr_t *avr, const char *path);
int elf_device_name(const char *path, char *out, size_t n);

/* uart_bridge.c */
int uart_bridge_init(sim_t *s, const char *link);
void uart_bridge_close(sim_t *s);
void uart_bridge_on_reset(sim_t *s);
int uart_bridge_poll_fd(sim_t *s, short *events); /* fd and events to poll, or -1 */
void uart_bridge_service(sim_t *s, short revents);
void uart_bridge_check_host(sim_t *s);
void uart_bridge_clear_stats(sim_t *s);

/* models.c */
void models_init(sim_t *s);
void models_on_reset(sim_t *s);
void models_clear_stats(sim_t *s);
void nunchuck_set_state(sim_t *s, int state);
void hx711_rearm(sim_t *s);
void limits_apply(sim_t *s);
void ir_apply(sim_t *s);
double pin_monitor_duty(sim_t *s, pin_monitor_t *m);
void pin_monitor_json(sim_t *s, pin_monitor_t *m, sbuf_t *b, int servo);

/* control.c */
void sb_printf(sbuf_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void sb_json_str(sbuf_t *b, const char *str);
int control_init(sim_t *s, const char *path);
void control_close(void);
int control_poll_fds(struct pollfd *fds, int max);
void control_service(sim_t *s, struct pollfd *fds, int n);

#endif
