/*
 * UART0 <-> pseudo-terminal bridge, with our own pty handling instead of simavr's uart_pty part:
 * - uart_pty links a fixed /tmp/simavr-uart0 name, spins on EIO when the host closes the port
 *   and drops bytes when its 512-byte FIFO fills; here the link path is chosen, a host may open
 *   and close the port at will, and host->AVR bytes are flow-controlled by the kernel's pty
 *   buffer (we stop reading when our queue is full), so nothing is lost or reordered.
 * - host->AVR bytes enter the AVR at line rate: one byte per UART frame time, computed from
 *   UBRR0/UCSR0 as simavr itself does (see README: simavr counts 11 bits per 8N1 frame), never
 *   faster than the firmware reads them.  Bytes that arrive while RXEN0 is off are lost, as on
 *   hardware, and counted.
 * - AVR->host bytes are dropped (and counted) while no host has the port open, like a USB
 *   serial bridge whose port is closed; otherwise they are queued and written non-blocking.
 * The bridge also decodes the board frames in both directions to measure how many cycles the
 * firmware takes from the last byte of a command frame to the first byte of its ACK.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include "avr_uart.h"
#include "sim.h"

/* USART0 registers (data-space addresses) of the ATmega48/88/168/328 family. */
#define R_UCSR0A 0xC0
#define R_UCSR0B 0xC1
#define R_UCSR0C 0xC2
#define R_UBRR0L 0xC4
#define R_UBRR0H 0xC5
#define R_UDR0 0xC6
#define B_RXC0 7
#define B_U2X0 1
#define B_RXEN0 4

/* simavr keeps a 64-byte receive FIFO; never let it fill (it would drop bytes). */
#define SIM_RX_FIFO_HEADROOM 48

static uint32_t q_count(byte_queue_t *q) { return q->tail - q->head; }
static uint32_t q_free(byte_queue_t *q) { return BRIDGE_QUEUE - q_count(q); }
static void q_push(byte_queue_t *q, uint8_t b) { q->buf[q->tail++ % BRIDGE_QUEUE] = b; }
static uint8_t q_pop(byte_queue_t *q) { return q->buf[q->head++ % BRIDGE_QUEUE]; }

static avr_uart_t *find_uart0(avr_t *avr)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && !strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == '0')
            return (avr_uart_t *)io;
    return NULL;
}

/* Cycles per UART frame as simavr's USART paces its receiver and transmitter (it counts start,
 * data, a parity bit even when parity is off, and stop bits: 11 bits for 8N1). */
static uint64_t uart_cycles_per_byte(sim_t *s)
{
    if (s->uart.uart0 && s->uart.uart0->cycles_per_byte)
        return s->uart.uart0->cycles_per_byte;
    avr_t *avr = s->avr;
    uint32_t ubrr = avr->data[R_UBRR0L] | ((avr->data[R_UBRR0H] & 0x0F) << 8);
    return (uint64_t)(ubrr + 1) * ((avr->data[R_UCSR0A] & (1 << B_U2X0)) ? 8 : 16) * 11;
}

/* simavr 1.6 computes the baud rate only when UBRR0L is written, so firmware that sets U2X0 (or
 * the frame format) after UBRR0 -- as is common, and right on hardware -- would run at half the
 * speed.  Recompute it on every UCSR0A/UCSR0C write, as the hardware effectively does. */
static void ucsr_write_wrapper(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    sim_t *s = param;
    int which = addr == R_UCSR0A ? 0 : 1;
    if (s->uart.orig_write[which])
        s->uart.orig_write[which](avr, addr, v, s->uart.orig_write_param[which]);
    else
        avr->data[addr] = v;
    avr_io_addr_t b = AVR_DATA_TO_IO(R_UBRR0L);
    if (avr->io[b].w.c)
        avr->io[b].w.c(avr, R_UBRR0L, avr->data[R_UBRR0L], avr->io[b].w.param);
}

static void wrap_ucsr(sim_t *s, int which, avr_io_addr_t addr)
{
    avr_io_addr_t a = AVR_DATA_TO_IO(addr);
    s->uart.orig_write[which] = s->avr->io[a].w.c;
    s->uart.orig_write_param[which] = s->avr->io[a].w.param;
    s->avr->io[a].w.c = ucsr_write_wrapper;
    s->avr->io[a].w.param = s;
}

/* ---- frame scanning (measurement only; never alters the bytes) ----------------------------- */
/* Feeds one byte to the firmware's own receiver; returns 1 when a good frame completed (its
 * fields then in sc->rx), -1 for a bad one, 0 otherwise. */
static int scan_byte(frame_scan_t *sc, uint8_t b, uint64_t cycle)
{
    int good;
    if (!sc->have_start) {
        sc->start_cycle = cycle;
        sc->have_start = 1;
    }
    good = ns_rx_feed(&sc->rx, b);
    if (b) {
        sc->len++;
        return 0;
    }
    if (!sc->len)
        return 0; /* a delimiter between frames */
    sc->len = 0;
    sc->have_start = 0;
    return good ? 1 : -1;
}

static void scan_in(uart_bridge_t *u, uint8_t b, uint64_t rx_end)
{
    int r = scan_byte(&u->scan_in, b, rx_end);
    const ns_rx_t *rx = &u->scan_in.rx;
    if (r < 0)
        u->bad_in++;
    if (r <= 0)
        return;
    u->frames_in++;
    if (NS_RX_FLAGS(rx) & NS_FLAG_ACK_REQ) { /* a command; its ACK closes the measurement */
        uint8_t seq = NS_RX_SEQ(rx);
        u->pending[seq].valid = 1;
        u->pending[seq].msg_id = NS_RX_MSG_ID(rx);
        u->pending[seq].rx_end = rx_end;
        u->pending[seq].first_tx = 0;
        u->await_first_tx = 1;
        u->await_seq = seq;
    }
}

static void scan_out(uart_bridge_t *u, uint8_t b, uint64_t cycle)
{
    int r = scan_byte(&u->scan_out, b, cycle);
    const ns_rx_t *rx = &u->scan_out.rx;
    if (r < 0)
        u->bad_out++;
    if (r <= 0)
        return;
    u->frames_out++;
    if (NS_RX_MSG_ID(rx) == NS_MSG_HELLO)
        u->hellos_out++;
    if (NS_RX_MSG_ID(rx) == NS_MSG_ACK && rx->len >= NS_ACK_SIZE) {
        u->acks_out++;
        uint8_t seq = NS_RX_PAYLOAD(rx)[0];
        if (u->pending[seq].valid) {
            frame_timing_t *t = &u->log[u->log_count++ % FRAME_LOG];
            t->seq = seq;
            t->msg_id = u->pending[seq].msg_id;
            t->rx_end = u->pending[seq].rx_end;
            t->ack_start = u->scan_out.start_cycle; /* kept by scan_byte after completion */
            t->first_tx = u->pending[seq].first_tx ? u->pending[seq].first_tx : t->ack_start;
            u->pending[seq].valid = 0;
        }
    }
}

/* ---- AVR side ------------------------------------------------------------------------------- */
static void uart_out_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    sim_t *s = param;
    uart_bridge_t *u = &s->uart;
    uint64_t now = s->avr->cycle;
    u->tx_bytes++;
    u->last_activity = now;
    if (u->await_first_tx && now >= u->pending[u->await_seq].rx_end) {
        u->pending[u->await_seq].first_tx = now;
        u->await_first_tx = 0;
    }
    scan_out(u, (uint8_t)value, now);
    if (!u->host_connected)
        uart_bridge_check_host(s); /* a host may have opened the port since the last look */
    if (!u->host_connected) {
        u->tx_dropped_no_host++;
        return;
    }
    if (!q_free(&u->to_host)) {
        u->tx_dropped_overflow++;
        return;
    }
    q_push(&u->to_host, (uint8_t)value);
}

static uint8_t udr_read_wrapper(struct avr_t *avr, avr_io_addr_t addr, void *param)
{
    sim_t *s = param;
    if (avr->data[R_UCSR0A] & (1 << B_RXC0))
        s->uart.udr_reads++;
    return s->uart.orig_read(avr, addr, s->uart.orig_read_param);
}

static avr_cycle_count_t inject_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    sim_t *s = param;
    uart_bridge_t *u = &s->uart;
    uint64_t cpb = uart_cycles_per_byte(s);
    if (!q_count(&u->to_avr)) {
        u->inject_armed = 0;
        return 0;
    }
    if (!(avr->data[R_UCSR0B] & (1 << B_RXEN0))) {
        q_pop(&u->to_avr); /* on the wire while the receiver is off: lost, as on hardware */
        u->rx_dropped_disabled++;
        return when + cpb;
    }
    uint64_t unread = u->rx_bytes - u->udr_reads;
    if (unread >= SIM_RX_FIFO_HEADROOM)
        return when + cpb; /* the firmware is not reading: hold the byte rather than lose it */
    if (unread >= 2)
        u->rx_hw_overrun_risk++; /* a real USART (2 bytes + shift register) would overrun */
    uint8_t b = q_pop(&u->to_avr);
    avr_raise_irq(u->irq + 1, b);
    u->rx_bytes++;
    u->last_activity = when;
    scan_in(u, b, when + cpb); /* RXC rises when the stop bit has been received */
    return when + cpb;
}

static void arm_injection(sim_t *s)
{
    if (s->uart.inject_armed || !q_count(&s->uart.to_avr))
        return;
    s->uart.inject_armed = 1;
    avr_cycle_timer_register(s->avr, 1, inject_timer, s);
}

static const char *irq_names[2] = {"8<ns.uart.from_avr", "8>ns.uart.to_avr"};

int uart_bridge_init(sim_t *s, const char *link)
{
    uart_bridge_t *u = &s->uart;
    int m, sl;
    u->sim = s;
    if (openpty(&m, &sl, u->slave_name, NULL, NULL) < 0) {
        fprintf(stderr, "ns-avr: cannot create a pty: %s\n", strerror(errno));
        return -1;
    }
    struct termios tio;
    tcgetattr(sl, &tio);
    cfmakeraw(&tio); /* no echo, no CR/LF translation, before any host opens it */
    cfsetispeed(&tio, B115200);
    cfsetospeed(&tio, B115200);
    tcsetattr(sl, TCSANOW, &tio);
    close(sl); /* only hosts hold the slave: POLLHUP on the master then tells "nobody there" */
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    fcntl(m, F_SETFD, FD_CLOEXEC);
    u->master = m;

    struct stat st;
    if (lstat(link, &st) == 0) {
        if (!S_ISLNK(st.st_mode)) {
            fprintf(stderr, "ns-avr: %s exists and is not a symlink; not replacing it\n", link);
            return -1;
        }
        unlink(link);
    }
    if (symlink(u->slave_name, link) != 0) {
        fprintf(stderr, "ns-avr: cannot create the link %s -> %s: %s\n", link, u->slave_name,
                strerror(errno));
        return -1;
    }
    snprintf(u->link, sizeof(u->link), "%s", link);

    /* disable simavr's "print UART lines to the console" */
    uint32_t f = 0;
    avr_ioctl(s->avr, AVR_IOCTL_UART_GET_FLAGS('0'), &f);
    f &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(s->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &f);

    u->irq = avr_alloc_irq(&s->avr->irq_pool, 0, 2, irq_names);
    avr_irq_t *src = avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT);
    avr_irq_t *dst = avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    if (!src || !dst) {
        fprintf(stderr, "ns-avr: this MCU has no UART0\n");
        return -1;
    }
    avr_connect_irq(src, u->irq + 0);
    avr_connect_irq(u->irq + 1, dst);
    avr_irq_register_notify(u->irq + 0, uart_out_hook, s);

    /* wrap simavr's UDR0 read handler to count what the firmware consumes */
    avr_io_addr_t a = AVR_DATA_TO_IO(R_UDR0);
    u->orig_read = s->avr->io[a].r.c;
    u->orig_read_param = s->avr->io[a].r.param;
    if (u->orig_read) {
        s->avr->io[a].r.c = udr_read_wrapper;
        s->avr->io[a].r.param = s;
    }
    u->uart0 = find_uart0(s->avr);
    wrap_ucsr(s, 0, R_UCSR0A);
    wrap_ucsr(s, 1, R_UCSR0C);
    u->host_connected = 0;
    return 0;
}

void uart_bridge_close(sim_t *s)
{
    uart_bridge_t *u = &s->uart;
    char target[256];
    if (u->link[0]) {
        ssize_t n = readlink(u->link, target, sizeof(target) - 1);
        if (n >= 0) {
            target[n] = 0;
            if (!strcmp(target, u->slave_name))
                unlink(u->link);
        }
    }
    if (u->master > 0)
        close(u->master);
    u->master = -1;
}

void uart_bridge_on_reset(sim_t *s)
{
    uart_bridge_t *u = &s->uart;
    u->inject_armed = 0; /* avr_reset() cancelled every cycle timer */
    u->udr_reads = u->rx_bytes; /* and emptied simavr's receive FIFO */
    memset(&u->scan_out, 0, sizeof(u->scan_out)); /* a frame cut by the reset is not a frame */
    arm_injection(s);
}

void uart_bridge_clear_stats(sim_t *s)
{
    uart_bridge_t *u = &s->uart;
    u->log_count = 0;
    memset(u->pending, 0, sizeof(u->pending));
}

/* ---- host side ------------------------------------------------------------------------------ */
static void host_gone(uart_bridge_t *u)
{
    u->tx_dropped_no_host += q_count(&u->to_host);
    u->to_host.head = u->to_host.tail;
    u->host_connected = 0;
}

void uart_bridge_check_host(sim_t *s)
{
    uart_bridge_t *u = &s->uart;
    struct pollfd p = {u->master, POLLIN, 0};
    if (poll(&p, 1, 0) < 0)
        return;
    if (p.revents & POLLHUP)
        host_gone(u);
    else
        u->host_connected = 1;
}

int uart_bridge_poll_fd(sim_t *s, short *events)
{
    uart_bridge_t *u = &s->uart;
    if (!u->host_connected)
        return -1; /* POLLHUP would wake every poll; uart_bridge_check_host watches for a host */
    *events = 0;
    if (q_free(&u->to_avr) >= 4096)
        *events |= POLLIN;
    if (q_count(&u->to_host))
        *events |= POLLOUT;
    return u->master;
}

void uart_bridge_service(sim_t *s, short revents)
{
    uart_bridge_t *u = &s->uart;
    uint8_t buf[4096];
    if (revents & POLLIN) {
        uint32_t room = q_free(&u->to_avr);
        ssize_t n = read(u->master, buf, room < sizeof(buf) ? room : sizeof(buf));
        if (n > 0) {
            for (ssize_t i = 0; i < n; i++)
                q_push(&u->to_avr, buf[i]);
            arm_injection(s);
        } else if (n < 0 && errno == EIO) {
            host_gone(u);
            return;
        }
    }
    if (revents & (POLLHUP | POLLERR)) { /* the host closed the port (what was sent is read) */
        host_gone(u);
        return;
    }
    while ((revents & POLLOUT) && q_count(&u->to_host)) {
        uint32_t head = u->to_host.head % BRIDGE_QUEUE;
        uint32_t chunk = q_count(&u->to_host);
        if (chunk > BRIDGE_QUEUE - head)
            chunk = BRIDGE_QUEUE - head;
        ssize_t n = write(u->master, u->to_host.buf + head, chunk);
        if (n <= 0) {
            if (n < 0 && errno == EIO)
                host_gone(u);
            break;
        }
        u->to_host.head += n;
    }
}
