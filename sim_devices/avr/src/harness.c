/*
 * ns-avr-harness: runs a Nightstand board ELF on simavr, paced to real time, with UART0 on a pty
 * (symlinked at --link), the board's peripherals modelled at the pins of ns_pins.h, and a JSON
 * lines control socket (--control).  Prints "ready <link>" on stdout once a host can talk to it;
 * exits cleanly (link, socket removed) on SIGTERM/SIGINT or a "quit" request.
 *
 * The main loop runs the core for a slice of SLICE_US of AVR time, services the pty and the
 * control socket, then compares AVR time (cycles / F_CPU) with a monotonic clock and sleeps in
 * ppoll() while ahead, so that I/O wakes it immediately.  When it falls more than MAX_LAG_MS
 * behind it gives up catching up (counts a slip) instead of running in a burst.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "sim_elf.h"
#include "sim.h"

#define SLICE_US 250
#define MAX_LAG_MS 100.0
#define MAX_POLL 24

static sim_t g_sim;
static volatile sig_atomic_t g_signalled;

double sim_cycles_to_us(sim_t *s, uint64_t cycles) { return cycles * 1e6 / (double)s->f_cpu; }
uint64_t sim_us_to_cycles(sim_t *s, double us) { return (uint64_t)llround(us * s->f_cpu / 1e6); }

static uint64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + ts.tv_nsec;
}

static double cpu_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + ts.tv_nsec / 1e9;
}

void sim_run_totals(sim_t *s, double *avr_s, double *wall_s, double *cpu_s)
{
    *avr_s = (s->avr->cycle - s->ready_cycle) / (double)s->f_cpu;
    *wall_s = (now_ns() - s->ready_wall_ns) / 1e9;
    *cpu_s = cpu_now_s() - s->ready_cpu_s;
}

const char *sim_cpu_state(sim_t *s)
{
    switch (s->avr->state) {
    case cpu_Running: return "running";
    case cpu_Sleeping: return "sleeping";
    case cpu_Done: return "done";
    case cpu_Crashed: return "crashed";
    case cpu_Stopped: return "stopped";
    default: return "other";
    }
}

/* ---- inputs driven by models ------------------------------------------------------------- */
static driven_port_t *port_of(sim_t *s, char port)
{
    return &s->ports[port - 'B'];
}

/* Drives (or releases, driven = 0) an input pin.  simavr's "external" state makes a driven pin
 * win over the pull-up logic that runs on every PORT write. */
void drive_input(sim_t *s, char port, int bit, int level, int driven)
{
    driven_port_t *p = port_of(s, port);
    p->name = port;
    if (driven)
        p->mask |= 1 << bit;
    else
        p->mask &= ~(1 << bit);
    p->value = (p->value & ~(1 << bit)) | ((level ? 1 : 0) << bit);
    avr_ioport_external_t ext = {.name = port, .mask = p->mask, .value = p->value & p->mask};
    avr_ioctl(s->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
    avr_raise_irq(avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), level ? 1 : 0);
}

/* After avr_reset() the PIN registers read 0 while the pin IRQs keep their last value (and are
 * filtered), so re-assert every driven level by toggling through the other value. */
void redrive_inputs(sim_t *s)
{
    for (int i = 0; i < 3; i++) {
        driven_port_t *p = &s->ports[i];
        for (int bit = 0; bit < 8; bit++) {
            if (!(p->mask & (1 << bit)))
                continue;
            avr_irq_t *irq = avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ('B' + i), bit);
            int level = (p->value >> bit) & 1;
            avr_raise_irq(irq, !level);
            avr_raise_irq(irq, level);
        }
    }
}

/* ---- INT0/INT1 level triggering ---------------------------------------------------------------
 * simavr 1.6 starts polling an INTn pin on every cycle once it goes low with the sense control
 * at "low level" (ISC = 00, the reset value), whether or not EIMSK enables the interrupt, and
 * polls until the pin goes high again.  The poll is a one-cycle timer, so a sleeping core was
 * stepped a cycle at a time as well.  The nightstand's light output (PD3 = INT1) is low whenever
 * the light is off: the core ran at a fraction of simavr's speed and idle sleep saved nothing.
 * A disabled INTn does nothing on the chip, so the harness keeps simavr's level polling only
 * while EIMSK enables that interrupt.  Enabling it with the pin already low in level mode
 * replays the falling edge to the module, which fires the interrupt and starts simavr's own
 * polling, as the hardware would fire at once. */
static avr_extint_t *extint_module(avr_t *avr)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (!strcmp(io->kind, "extint"))
            return (avr_extint_t *)io;
    return NULL;
}

static int pin_level(avr_t *avr, uint32_t port_ioctl, int bit)
{
    avr_ioport_state_t st;
    if (avr_ioctl(avr, AVR_IOCTL_IOPORT_GETSTATE(port_ioctl & 0xFF), &st) < 0)
        return 1;
    return (st.pin >> bit) & 1;
}

/* Level polling on for the enabled INTn, off for the others; `newly` is the EIMSK bits just
 * set. */
static void extint_follow_enable(sim_t *s, uint8_t newly)
{
    avr_extint_t *x = s->extint;
    if (!x)
        return;
    for (int i = 0; i < EXTINT_COUNT; i++) {
        if (!x->eint[i].port_ioctl || !x->eint[i].isc[1].reg)
            continue; /* no such INT, or one without a level mode */
        int on = avr_regbit_get(s->avr, x->eint[i].vector.enable);
        x->eint[i].strict_lvl_trig = on;
        if (!on || !((newly >> x->eint[i].vector.enable.bit) & 1) ||
            avr_regbit_get(s->avr, x->eint[i].isc[0]) || avr_regbit_get(s->avr, x->eint[i].isc[1]))
            continue;
        /* just enabled at low level.  The chip keeps INTFn clear in level mode; simavr sets it
         * when the pin goes low while the interrupt is disabled, and then never fires. */
        avr_regbit_clear(s->avr, x->eint[i].vector.raised);
        if (!pin_level(s->avr, x->eint[i].port_ioctl, x->eint[i].port_pin)) {
            avr_raise_irq(x->io.irq + i, 1);
            avr_raise_irq(x->io.irq + i, 0);
        }
    }
}

static void eimsk_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    uint8_t before = avr->data[addr];
    avr_core_watch_write(avr, addr, v);
    extint_follow_enable(param, (uint8_t)(v & ~before));
}

static void extint_init(sim_t *s)
{
    s->extint = extint_module(s->avr);
    if (!s->extint)
        return;
    avr_io_addr_t eimsk = s->extint->eint[0].vector.enable.reg;
    if (eimsk)
        avr_register_io_write(s->avr, eimsk, eimsk_write, s);
    extint_follow_enable(s, 0); /* after the reset in avr_init(): every INTn is disabled */
}

/* ---- resets ---------------------------------------------------------------------------------- */
/* A pseudo I/O module: avr_reset() calls its reset hook (before the core's own modules, which
 * are registered earlier and so come later in the list).  The work is deferred to the main loop,
 * where the reset is complete and the reset flags are set. */
static void reset_hook(avr_io_t *io)
{
    g_sim.reset_seen = 1;
}

static avr_io_t reset_io = {.kind = "ns-reset", .reset = reset_hook};

static void after_reset(sim_t *s)
{
    s->reset_seen = 0;
    s->resets++;
    s->last_reset_cycle = s->avr->cycle;
    if (s->external_reset_requested) {
        s->external_resets++;
        s->external_reset_requested = 0;
        avr_regbit_set(s->avr, s->avr->reset_flags.extrf);
    } else if (avr_regbit_get(s->avr, s->avr->reset_flags.wdrf)) {
        s->watchdog_resets++;
    }
    extint_follow_enable(s, 0); /* simavr's reset turned level polling back on */
    uart_bridge_on_reset(s);
    models_on_reset(s);
    extern void arm_tick(sim_t * s);
    arm_tick(s);
}

void sim_request_external_reset(sim_t *s)
{
    s->external_reset_requested = 1;
    avr_reset(s->avr); /* called between slices, never from inside an instruction */
    after_reset(s);
}

/* Bounds how far a sleeping core jumps ahead, so host bytes are injected without delay. */
static avr_cycle_count_t tick_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    return when + sim_us_to_cycles(&g_sim, SLICE_US);
}

void arm_tick(sim_t *s)
{
    avr_cycle_timer_register(s->avr, sim_us_to_cycles(s, SLICE_US), tick_timer, NULL);
}

/* simavr's own sleep callback usleeps during SLEEP; pacing is done here instead. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long) {}

static void logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    if (level > (avr ? avr->log : LOG_ERROR))
        return;
    vfprintf(stderr, fmt, ap); /* stdout carries only the ready line */
}

static void on_signal(int sig) { g_signalled = sig; }

static void usage(void)
{
    fprintf(stderr, "usage: ns-avr-harness --board nightstand|bedsense --elf FILE --link PATH\n"
                    "       [--control PATH] [--mcu NAME] [--freq HZ] [--speed FACTOR] [--log N]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    sim_t *s = &g_sim;
    const char *board = NULL, *elf = NULL, *link = NULL, *control = NULL, *mcu = "atmega328p";
    uint32_t freq = 0;
    int mcu_given = 0;
    int log_level = LOG_ERROR;
    s->speed = 1.0;
    static struct option opts[] = {
        {"board", 1, 0, 'b'}, {"elf", 1, 0, 'e'},   {"link", 1, 0, 'l'},
        {"control", 1, 0, 'c'}, {"mcu", 1, 0, 'm'}, {"freq", 1, 0, 'f'},
        {"speed", 1, 0, 's'}, {"log", 1, 0, 'v'},   {0, 0, 0, 0}};
    int o;
    while ((o = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (o) {
        case 'b': board = optarg; break;
        case 'e': elf = optarg; break;
        case 'l': link = optarg; break;
        case 'c': control = optarg; break;
        case 'm': mcu = optarg; mcu_given = 1; break;
        case 'f': freq = strtoul(optarg, NULL, 0); break;
        case 's': s->speed = atof(optarg); break;
        case 'v': log_level = atoi(optarg); break;
        default: usage();
        }
    }
    if (!board || !elf || !link)
        usage();
    if (!strcmp(board, "nightstand"))
        s->board = BOARD_NIGHTSTAND;
    else if (!strcmp(board, "bedsense"))
        s->board = BOARD_BEDSENSE;
    else
        usage();

    avr_global_logger_set(logger);
    /* the library may be built with or without ELF symbols: leave room either way */
    static union { elf_firmware_t f; char pad[sizeof(elf_firmware_t) + 4096]; } fw;
    memset(&fw, 0, sizeof(fw));
    if (elf_read_firmware(elf, &fw.f) != 0) {
        fprintf(stderr, "ns-avr: cannot read the ELF %s\n", elf);
        return 1;
    }
    /* MCU: the ELF's AVR_MCU section, else avr-gcc's device note, else --mcu */
    const char *mcu_source = "mmcu section";
    if (!fw.f.mmcu[0]) {
        mcu_source = "device note";
        if (mcu_given || elf_device_name(elf, fw.f.mmcu, sizeof(fw.f.mmcu)) != 0) {
            snprintf(fw.f.mmcu, sizeof(fw.f.mmcu), "%s", mcu);
            mcu_source = mcu_given ? "--mcu" : "default";
        }
    }
    snprintf(s->mcu_source, sizeof(s->mcu_source), "%s", mcu_source);
    if (freq)
        fw.f.frequency = freq;
    if (!fw.f.frequency)
        fw.f.frequency = NS_F_CPU;
    s->avr = avr_make_mcu_by_name(fw.f.mmcu);
    if (!s->avr) {
        fprintf(stderr, "ns-avr: simavr does not know the MCU '%s'\n", fw.f.mmcu);
        return 1;
    }
    avr_init(s->avr);
    s->avr->log = log_level;
    avr_load_firmware(s->avr, &fw.f);
    if (load_flash_segments(s->avr, elf) != 0) {
        fprintf(stderr, "ns-avr: cannot load the flash image of %s\n", elf);
        return 1;
    }
    s->f_cpu = s->avr->frequency = fw.f.frequency;
    /* the ADC needs the reference voltages: AVcc = Vcc = 5 V on both boards */
    if (!s->avr->vcc)
        s->avr->vcc = 5000;
    if (!s->avr->avcc)
        s->avr->avcc = 5000;
    if (!s->avr->aref)
        s->avr->aref = 5000;
    s->avr->sleep = no_sleep;

    avr_register_io(s->avr, &reset_io);
    extint_init(s);
    models_init(s);
    if (uart_bridge_init(s, link) != 0)
        return 1;
    if (control && control_init(s, control) != 0) {
        uart_bridge_close(s);
        return 1;
    }
    arm_tick(s);

    /* The harness dies with the process that started it: a parent killed by SIGKILL cannot
     * stop it, so it watches its parent id (it changes when the parent dies and the harness is
     * re-parented).  Not PR_SET_PDEATHSIG: that fires when the parent *thread* ends, and a
     * parent may well start harnesses from a worker thread. */
    pid_t parent = getppid();
    uint64_t parent_checked = now_ns();

    struct sigaction sa = {.sa_handler = on_signal};
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGHUP, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    fprintf(stderr, "ns-avr: %s %s (from the %s) at %u Hz, UART0 on %s -> %s\n", board, fw.f.mmcu, mcu_source, s->f_cpu,
            link, s->uart.slave_name);
    printf("ready %s\n", link);
    fflush(stdout);
    s->ready_cycle = s->avr->cycle;
    s->ready_wall_ns = now_ns();
    s->ready_cpu_s = cpu_now_s();

    uint64_t slice = sim_us_to_cycles(s, SLICE_US);
    uint64_t base_wall = now_ns(), base_cycle = s->avr->cycle;
    uint64_t rate_wall = base_wall, rate_cycle = base_cycle;
    while (!s->stop && !g_signalled) {
        /* how far ahead of the wall clock is the AVR?  Run a slice only when it is not. */
        int runnable = s->avr->state == cpu_Running || s->avr->state == cpu_Sleeping;
        uint64_t wall = now_ns();
        if (wall - parent_checked >= 100000000ull) { /* every 100 ms */
            parent_checked = wall;
            if (getppid() != parent) {
                fprintf(stderr, "ns-avr: the process that started me (pid %d) is gone: exiting\n",
                        (int)parent);
                break;
            }
        }
        int64_t ahead_ns = 0;
        if (!runnable) {
            ahead_ns = 10000000; /* halted core (crashed, or slept with interrupts off) */
            base_wall = wall;
            base_cycle = s->avr->cycle;
        } else if (s->speed > 0) {
            double sim_ns = (s->avr->cycle - base_cycle) * 1e9 / s->f_cpu / s->speed;
            ahead_ns = (int64_t)(sim_ns - (double)(wall - base_wall));
            double lag_ms = -ahead_ns / 1e6;
            s->last_lag_ms = lag_ms > 0 ? lag_ms : 0;
            if (lag_ms > s->max_lag_ms)
                s->max_lag_ms = lag_ms;
            if (lag_ms > MAX_LAG_MS) { /* cannot keep up: re-anchor rather than burst */
                s->slips++;
                base_wall = wall;
                base_cycle = s->avr->cycle;
                ahead_ns = 0;
            }
        }
        if (wall - rate_wall >= 1000000000ull) {
            s->rate_measured = (double)(s->avr->cycle - rate_cycle) / s->f_cpu /
                               ((wall - rate_wall) / 1e9);
            rate_wall = wall;
            rate_cycle = s->avr->cycle;
        }
        if (runnable && ahead_ns <= 0) {
            /* a connected host's hang-up wakes ppoll below (POLLHUP): only a port nobody has
             * open needs looking at, so that output from this slice reaches a new host */
            if (!s->uart.host_connected)
                uart_bridge_check_host(s);
            uint64_t target = s->avr->cycle + slice;
            while (s->avr->cycle < target && !s->reset_seen &&
                   (s->avr->state == cpu_Running || s->avr->state == cpu_Sleeping))
                avr_run(s->avr);
            if (s->reset_seen)
                after_reset(s);
        }

        /* I/O; while ahead, sleep in ppoll (woken by any I/O, a host's hang-up included) */
        if (!s->uart.host_connected)
            uart_bridge_check_host(s);
        struct pollfd fds[MAX_POLL];
        int n = 0;
        short ev;
        int ufd = uart_bridge_poll_fd(s, &ev);
        if (ufd >= 0) {
            fds[n].fd = ufd;
            fds[n].events = ev;
            fds[n].revents = 0;
            n++;
        }
        int cbase = n;
        n += control_poll_fds(fds + n, MAX_POLL - n);
        if (!s->uart.host_connected && ahead_ns > 2000000)
            ahead_ns = 2000000; /* notice a host opening the port within 2 ms */
        struct timespec to = {0, 0};
        if (ahead_ns > 0) {
            to.tv_sec = ahead_ns / 1000000000;
            to.tv_nsec = ahead_ns % 1000000000;
        }
        int r = ppoll(fds, n, &to, NULL);
        if (r < 0 && errno != EINTR)
            break;
        if (r > 0) {
            if (ufd >= 0 && fds[0].revents)
                uart_bridge_service(s, fds[0].revents);
            control_service(s, fds + cbase, n - cbase);
        }
        if (s->reset_seen)
            after_reset(s);
    }

    control_close();
    uart_bridge_close(s);
    fprintf(stderr, "ns-avr: stopped after %.3f s of AVR time, %llu resets\n",
            sim_cycles_to_us(s, s->avr->cycle) / 1e6, (unsigned long long)s->resets);
    avr_terminate(s->avr);
    return 0;
}
