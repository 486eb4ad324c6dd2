/*
 * Control channel: JSON lines on a Unix stream socket.  Each request is one JSON object on one
 * line; each gets exactly one response line, {"ok":true,...} or {"ok":false,"error":"..."}.
 * Requests are handled between core slices, so a response describes the board at one instant.
 * See sim_devices/avr/README.md for the commands.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "json.h"
#include "sim.h"

#define MAX_CLIENTS 8
#define LINE_MAX_BYTES 16384

typedef struct client {
    int fd;
    char buf[LINE_MAX_BYTES];
    size_t len;
} client_t;

static int listen_fd = -1;
static char sock_path[108];
static client_t clients[MAX_CLIENTS];
static jdoc_t doc;

/* ---- output buffer ----------------------------------------------------------------------------- */
void sb_printf(sbuf_t *b, const char *fmt, ...)
{
    va_list ap;
    for (;;) {
        size_t room = b->cap - b->len;
        va_start(ap, fmt);
        int n = vsnprintf(b->p ? b->p + b->len : NULL, b->p ? room : 0, fmt, ap);
        va_end(ap);
        if (n < 0)
            return;
        if (b->p && (size_t)n < room) {
            b->len += n;
            return;
        }
        b->cap = (b->cap + n + 1) * 2;
        b->p = realloc(b->p, b->cap);
    }
}

void sb_json_str(sbuf_t *b, const char *str)
{
    sb_printf(b, "\"");
    for (; *str; str++) {
        if (*str == '"' || *str == '\\')
            sb_printf(b, "\\%c", *str);
        else if ((unsigned char)*str < 0x20)
            sb_printf(b, "\\u%04x", *str);
        else
            sb_printf(b, "%c", *str);
    }
    sb_printf(b, "\"");
}

/* ---- request helpers --------------------------------------------------------------------------- */
static int get_int(int node, long *out, long lo, long hi, const char **err, const char *what)
{
    static char msg[160];
    if (node < 0)
        return 0;
    jnode_t *n = &doc.n[node];
    if (n->t == J_TRUE || n->t == J_FALSE) {
        *out = n->t == J_TRUE;
    } else if (n->t == J_NUM && n->num == (double)(long)n->num) {
        *out = (long)n->num;
    } else {
        snprintf(msg, sizeof(msg), "%s must be an integer", what);
        *err = msg;
        return -1;
    }
    if (*out < lo || *out > hi) {
        snprintf(msg, sizeof(msg), "%s = %ld is outside %ld..%ld", what, *out, lo, hi);
        *err = msg;
        return -1;
    }
    return 1;
}

static int get_bool(int node, int *out, const char **err, const char *what)
{
    static char msg[160];
    if (node < 0)
        return 0;
    if (doc.n[node].t == J_TRUE || doc.n[node].t == J_FALSE) {
        *out = doc.n[node].t == J_TRUE;
        return 1;
    }
    snprintf(msg, sizeof(msg), "%s must be true or false", what);
    *err = msg;
    return -1;
}

static int int_array(int node, long *vals, int count, long lo, long hi, const char **err,
                     const char *what)
{
    static char msg[160];
    if (node < 0)
        return 0;
    if (doc.n[node].t != J_ARR || json_len(&doc, node) != count) {
        snprintf(msg, sizeof(msg), "%s must be a list of %d integers", what, count);
        *err = msg;
        return -1;
    }
    for (int i = 0; i < count; i++)
        if (get_int(json_at(&doc, node, i), &vals[i], lo, hi, err, what) < 0)
            return -1;
    return 1;
}

/* ---- commands ---------------------------------------------------------------------------------- */
static const char *nunchuck_state_name(int st)
{
    return st == NUNCHUCK_OK ? "ok" : st == NUNCHUCK_UNINITIALISED ? "uninitialised" : "unplugged";
}

static void frame_stats(sim_t *s, sbuf_t *b, int with_list)
{
    uart_bridge_t *u = &s->uart;
    uint64_t n = u->log_count < FRAME_LOG ? u->log_count : FRAME_LOG;
    uint64_t first = u->log_count - n, maxc = 0, sum = 0;
    for (uint64_t i = first; i < u->log_count; i++) {
        frame_timing_t *t = &u->log[i % FRAME_LOG];
        uint64_t c = t->ack_start > t->rx_end ? t->ack_start - t->rx_end : 0;
        sum += c;
        if (c > maxc)
            maxc = c;
    }
    sb_printf(b, "\"frame_timing\":{\"count\":%llu,\"max_cycles\":%llu,\"mean_cycles\":%.1f,"
                 "\"max_us\":%.2f",
              (unsigned long long)u->log_count, (unsigned long long)maxc,
              n ? (double)sum / n : 0.0, sim_cycles_to_us(s, maxc));
    if (with_list) {
        sb_printf(b, ",\"frames\":[");
        for (uint64_t i = first; i < u->log_count; i++) {
            frame_timing_t *t = &u->log[i % FRAME_LOG];
            uint64_t c = t->ack_start > t->rx_end ? t->ack_start - t->rx_end : 0;
            uint64_t f = t->first_tx > t->rx_end ? t->first_tx - t->rx_end : 0;
            sb_printf(b, "%s{\"seq\":%u,\"msg_id\":%u,\"rx_end_cycle\":%llu,\"cycles\":%llu,"
                         "\"first_tx_cycles\":%llu}",
                      i == first ? "" : ",", t->seq, t->msg_id, (unsigned long long)t->rx_end,
                      (unsigned long long)c, (unsigned long long)f);
        }
        sb_printf(b, "]");
    }
    sb_printf(b, "}");
}

static void cmd_get(sim_t *s, sbuf_t *b)
{
    avr_t *avr = s->avr;
    uart_bridge_t *u = &s->uart;
    sb_printf(b, ",\"mcu_source\":\"%s\"", s->mcu_source);
    sb_printf(b, ",\"board\":\"%s\",\"mcu\":\"%s\",\"f_cpu\":%u,\"cycles\":%llu,\"time_s\":%.6f,"
                 "\"cpu_state\":\"%s\",\"pc\":%u",
              s->board == BOARD_NIGHTSTAND ? "nightstand" : "bedsense", avr->mmcu, s->f_cpu,
              (unsigned long long)avr->cycle, sim_cycles_to_us(s, avr->cycle) / 1e6,
              sim_cpu_state(s), (unsigned)avr->pc);
    sb_printf(b, ",\"resets\":%llu,\"watchdog_resets\":%llu,\"external_resets\":%llu,"
                 "\"last_reset_cycle\":%llu",
              (unsigned long long)s->resets, (unsigned long long)s->watchdog_resets,
              (unsigned long long)s->external_resets, (unsigned long long)s->last_reset_cycle);
    double avr_s, wall_s, cpu_s;
    sim_run_totals(s, &avr_s, &wall_s, &cpu_s);
    sb_printf(b, ",\"pacing\":{\"speed\":%g,\"rate\":%.4f,\"lag_ms\":%.3f,\"max_lag_ms\":%.3f,"
                 "\"slips\":%llu,\"avr_s\":%.3f,\"wall_s\":%.3f,\"cpu_s\":%.3f}",
              s->speed, s->rate_measured, s->last_lag_ms, s->max_lag_ms,
              (unsigned long long)s->slips, avr_s, wall_s, cpu_s);
    sb_printf(b, ",\"uart\":{\"host_connected\":%s,\"rx_bytes\":%llu,\"tx_bytes\":%llu,"
                 "\"rx_queued\":%u,\"rx_dropped_rx_disabled\":%llu,\"tx_dropped_no_host\":%llu,"
                 "\"tx_dropped_overflow\":%llu,\"rx_hw_overrun_risk\":%llu,\"frames_in\":%llu,"
                 "\"frames_out\":%llu,\"bad_frames_in\":%llu,\"bad_frames_out\":%llu,"
                 "\"hellos\":%llu,\"acks\":%llu,\"udr_reads\":%llu}",
              u->host_connected ? "true" : "false", (unsigned long long)u->rx_bytes,
              (unsigned long long)u->tx_bytes, u->to_avr.tail - u->to_avr.head,
              (unsigned long long)u->rx_dropped_disabled,
              (unsigned long long)u->tx_dropped_no_host,
              (unsigned long long)u->tx_dropped_overflow,
              (unsigned long long)u->rx_hw_overrun_risk, (unsigned long long)u->frames_in,
              (unsigned long long)u->frames_out, (unsigned long long)u->bad_in,
              (unsigned long long)u->bad_out, (unsigned long long)u->hellos_out,
              (unsigned long long)u->acks_out, (unsigned long long)u->udr_reads);
    sb_printf(b, ",\"uart_rx_bytes\":%llu,\"uart_tx_bytes\":%llu", (unsigned long long)u->rx_bytes,
              (unsigned long long)u->tx_bytes);
    sb_printf(b, ",");
    frame_stats(s, b, 0);
    sb_printf(b, ",\"led\":");
    pin_monitor_json(s, &s->led, b, 0);
    if (s->board == BOARD_NIGHTSTAND) {
        sb_printf(b, ",\"servo_us\":[");
        for (int i = 0; i <= NS_MAX_TRAYS; i++)
            sb_printf(b, "%s%.3f", i ? "," : "", sim_cycles_to_us(s, s->servo[i].width));
        sb_printf(b, "],\"servo_jitter_us\":[");
        for (int i = 0; i <= NS_MAX_TRAYS; i++)
            sb_printf(b, "%s%.3f", i ? "," : "", s->servo[i].jitter_max_us);
        sb_printf(b, "],\"servo_jitter_uart_busy_us\":[");
        for (int i = 0; i <= NS_MAX_TRAYS; i++)
            sb_printf(b, "%s%.3f", i ? "," : "", s->servo[i].jitter_uart_max_us);
        sb_printf(b, "],\"servos\":{");
        for (int i = 0; i <= NS_MAX_TRAYS; i++) {
            sb_printf(b, "%s\"%s\":", i ? "," : "", s->servo[i].name);
            pin_monitor_json(s, &s->servo[i], b, 1);
        }
        sb_printf(b, "},\"lift\":{\"in1\":%d,\"in2\":%d,\"pwm_duty\":%.4f,\"ocr0a\":%u,"
                     "\"tccr0a\":%u,\"pwm\":",
                  s->lift_in1.level, s->lift_in2.level, pin_monitor_duty(s, &s->lift_pwm),
                  avr->data[0x47], avr->data[0x44]); /* OCR0A, TCCR0A */
        pin_monitor_json(s, &s->lift_pwm, b, 0);
        sb_printf(b, "},\"light\":");
        pin_monitor_json(s, &s->light, b, 0);
        sb_printf(b, ",\"light_duty\":%.4f,\"ocr2b\":%u", pin_monitor_duty(s, &s->light),
                  avr->data[0xB4]); /* OCR2B */
        sb_printf(b, ",\"limits\":{\"top\":%s,\"bottom\":%s}",
                  s->limit_top_closed ? "true" : "false",
                  s->limit_bottom_closed ? "true" : "false");
        sb_printf(b, ",\"ir_mv\":%d", s->ir_mv);
        nunchuck_t *n = &s->nunchuck;
        sb_printf(b, ",\"nunchuck\":{\"state\":\"%s\",\"joy_x\":%d,\"joy_y\":%d,\"accel_x\":%d,"
                     "\"accel_y\":%d,\"accel_z\":%d,\"c\":%s,\"z\":%s,\"starts\":%llu,"
                     "\"naks\":%llu,\"reads\":%llu,\"bytes_read\":%llu,\"writes\":%llu,"
                     "\"inits\":%llu}",
                  nunchuck_state_name(n->state), n->joy_x, n->joy_y, n->accel_x, n->accel_y,
                  n->accel_z, n->c ? "true" : "false", n->z ? "true" : "false",
                  (unsigned long long)n->starts, (unsigned long long)n->naks,
                  (unsigned long long)n->reads, (unsigned long long)n->bytes_read,
                  (unsigned long long)n->writes, (unsigned long long)n->inits);
    } else {
        hx711_bank_t *h = &s->hx;
        sb_printf(b, ",\"hx711_pulses\":%llu,\"hx711\":{\"rate_hz\":%d,\"sck\":%d,"
                     "\"powered_down\":%s,\"power_downs\":%llu,\"cells\":[",
                  (unsigned long long)h->pulses, h->rate ? 80 : 10, h->sck,
                  h->powered_down ? "true" : "false", (unsigned long long)h->power_downs);
        for (int i = 0; i < NS_HX_CELLS; i++) {
            hx711_cell_t *c = &h->cell[i];
            sb_printf(b, "%s{\"value\":%d,\"value_b\":%d,\"missing\":%s,\"desync_us\":%d,"
                         "\"dout\":%d,\"ready\":%s,\"gain_pulses\":%d,\"conversions\":%llu,"
                         "\"reads\":%llu,\"overwritten\":%llu,\"bad_reads\":%llu,"
                         "\"last_read_pulses\":%llu,\"last_value_out\":%d}",
                      i ? "," : "", c->value_a, c->value_b, c->missing ? "true" : "false",
                      c->offset_us, c->dout, c->ready ? "true" : "false", c->gain_pulses,
                      (unsigned long long)c->conversions, (unsigned long long)c->reads,
                      (unsigned long long)c->overwritten, (unsigned long long)c->bad_reads,
                      (unsigned long long)c->last_read_pulses, c->last_value_out);
        }
        sb_printf(b, "]}");
    }
}

static const char *cmd_set(sim_t *s, int root, sbuf_t *b)
{
    const char *err = NULL;
    long v;
    int bv = 0;
    int nn = json_get(&doc, root, "nunchuck");
    if (nn >= 0) {
        if (s->board != BOARD_NIGHTSTAND)
            return "the bedsense board has no Nunchuck";
        if (doc.n[nn].t != J_OBJ)
            return "nunchuck must be an object";
        nunchuck_t *n = &s->nunchuck;
        struct { const char *k; int *dst; long hi; } f[] = {
            {"joy_x", &n->joy_x, 255},     {"joy_y", &n->joy_y, 255},
            {"accel_x", &n->accel_x, 1023}, {"accel_y", &n->accel_y, 1023},
            {"accel_z", &n->accel_z, 1023}};
        for (unsigned i = 0; i < sizeof(f) / sizeof(f[0]); i++) {
            int r = get_int(json_get(&doc, nn, f[i].k), &v, 0, f[i].hi, &err, f[i].k);
            if (r < 0)
                return err;
            if (r)
                *f[i].dst = v;
        }
        if (get_bool(json_get(&doc, nn, "c"), &bv, &err, "c") < 0)
            return err;
        else if (json_get(&doc, nn, "c") >= 0)
            n->c = bv;
        if (get_bool(json_get(&doc, nn, "z"), &bv, &err, "z") < 0)
            return err;
        else if (json_get(&doc, nn, "z") >= 0)
            n->z = bv;
    }
    int r = get_int(json_get(&doc, root, "ir_mv"), &v, 0, 5500, &err, "ir_mv");
    if (r < 0)
        return err;
    if (r) {
        s->ir_mv = v;
        ir_apply(s);
    }
    int lim = json_get(&doc, root, "limits");
    if (lim >= 0) {
        if (doc.n[lim].t != J_OBJ)
            return "limits must be an object";
        if (get_bool(json_get(&doc, lim, "top"), &bv, &err, "limits.top") < 0)
            return err;
        else if (json_get(&doc, lim, "top") >= 0)
            s->limit_top_closed = bv;
        if (get_bool(json_get(&doc, lim, "bottom"), &bv, &err, "limits.bottom") < 0)
            return err;
        else if (json_get(&doc, lim, "bottom") >= 0)
            s->limit_bottom_closed = bv;
        limits_apply(s);
    }
    long vals[NS_HX_CELLS];
    r = int_array(json_get(&doc, root, "loads"), vals, NS_HX_CELLS, -0x800000, 0x7FFFFF, &err,
                  "loads");
    if (r < 0)
        return err;
    if (r)
        for (int i = 0; i < NS_HX_CELLS; i++)
            s->hx.cell[i].value_a = vals[i];
    r = int_array(json_get(&doc, root, "loads_b"), vals, NS_HX_CELLS, -0x800000, 0x7FFFFF, &err,
                  "loads_b");
    if (r < 0)
        return err;
    if (r)
        for (int i = 0; i < NS_HX_CELLS; i++)
            s->hx.cell[i].value_b = vals[i];
    (void)b;
    return NULL;
}

static const char *cmd_hx711(sim_t *s, int root)
{
    const char *err = NULL;
    if (s->board != BOARD_BEDSENSE)
        return "only the bedsense board has HX711";
    int m = json_get(&doc, root, "missing");
    if (m >= 0) {
        if (doc.n[m].t != J_ARR)
            return "missing must be a list of cell indices";
        int missing[NS_HX_CELLS] = {0};
        for (int i = 0; i < json_len(&doc, m); i++) {
            long idx;
            if (get_int(json_at(&doc, m, i), &idx, 0, NS_HX_CELLS - 1, &err, "missing[]") < 0)
                return err;
            missing[idx] = 1;
        }
        for (int i = 0; i < NS_HX_CELLS; i++)
            s->hx.cell[i].missing = missing[i];
    }
    long vals[NS_HX_CELLS];
    int r = int_array(json_get(&doc, root, "desync_us"), vals, NS_HX_CELLS, -50000, 50000, &err,
                      "desync_us");
    if (r < 0)
        return err;
    if (r)
        for (int i = 0; i < NS_HX_CELLS; i++)
            s->hx.cell[i].offset_us = vals[i];
    if (m >= 0 || r)
        hx711_rearm(s);
    return NULL;
}

static void handle_line(sim_t *s, client_t *c, char *line)
{
    sbuf_t b = {0};
    const char *err = NULL;
    int root = json_parse(&doc, line);
    int cmd = root >= 0 ? json_get(&doc, root, "cmd") : -1;
    const char *name = cmd >= 0 && doc.n[cmd].t == J_STR ? doc.n[cmd].str : NULL;
    sb_printf(&b, "{\"ok\":true");
    if (root < 0) {
        err = doc.error;
    } else if (doc.n[root].t != J_OBJ || !name) {
        err = "a request is an object with a \"cmd\" string";
    } else if (!strcmp(name, "get")) {
        cmd_get(s, &b);
    } else if (!strcmp(name, "set")) {
        err = cmd_set(s, root, &b);
    } else if (!strcmp(name, "nunchuck")) {
        int st = json_get(&doc, root, "state");
        const char *v = st >= 0 && doc.n[st].t == J_STR ? doc.n[st].str : "";
        if (s->board != BOARD_NIGHTSTAND)
            err = "the bedsense board has no Nunchuck";
        else if (!strcmp(v, "unplugged"))
            nunchuck_set_state(s, NUNCHUCK_UNPLUGGED);
        else if (!strcmp(v, "uninitialised") || !strcmp(v, "uninitialized"))
            nunchuck_set_state(s, NUNCHUCK_UNINITIALISED);
        else if (!strcmp(v, "ok"))
            nunchuck_set_state(s, NUNCHUCK_OK);
        else
            err = "state must be \"unplugged\", \"uninitialised\" or \"ok\"";
    } else if (!strcmp(name, "hx711")) {
        err = cmd_hx711(s, root);
    } else if (!strcmp(name, "reset")) {
        sim_request_external_reset(s);
        sb_printf(&b, ",\"resets\":%llu", (unsigned long long)s->resets);
    } else if (!strcmp(name, "clear_stats")) {
        models_clear_stats(s);
        uart_bridge_clear_stats(s);
        s->max_lag_ms = 0;
    } else if (!strcmp(name, "frame_timing")) {
        sb_printf(&b, ",");
        frame_stats(s, &b, 1);
    } else if (!strcmp(name, "cycles_since")) {
        int cy = json_get(&doc, root, "cycle");
        if (cy < 0 || doc.n[cy].t != J_NUM) {
            err = "cycles_since needs \"cycle\": a value of \"cycles\" from an earlier get";
        } else {
            uint64_t since = (uint64_t)doc.n[cy].num;
            uint64_t d = s->avr->cycle > since ? s->avr->cycle - since : 0;
            sb_printf(&b, ",\"cycles\":%llu,\"us\":%.3f", (unsigned long long)d,
                      sim_cycles_to_us(s, d));
        }
    } else if (!strcmp(name, "quit")) {
        s->stop = 1;
    } else {
        static char msg[200];
        snprintf(msg, sizeof(msg),
                 "unknown cmd \"%.60s\" (get, set, nunchuck, hx711, reset, clear_stats, "
                 "frame_timing, cycles_since, quit)",
                 name);
        err = msg;
    }
    if (err) {
        b.len = 0;
        sb_printf(&b, "{\"ok\":false,\"error\":");
        sb_json_str(&b, err);
    }
    sb_printf(&b, "}\n");
    /* responses are small; a client that does not read them is dropped */
    size_t off = 0;
    while (off < b.len) {
        ssize_t n = write(c->fd, b.p + off, b.len - off);
        if (n <= 0) {
            if (n < 0 && errno == EINTR)
                continue;
            if (n < 0 && errno == EAGAIN) {
                struct pollfd p = {c->fd, POLLOUT, 0};
                if (poll(&p, 1, 1000) > 0)
                    continue;
            }
            close(c->fd);
            c->fd = -1;
            break;
        }
        off += n;
    }
    free(b.p);
}

int control_init(sim_t *s, const char *path)
{
    struct sockaddr_un addr = {.sun_family = AF_UNIX};
    if (strlen(path) >= sizeof(addr.sun_path)) {
        fprintf(stderr, "ns-avr: control socket path too long (max %zu): %s\n",
                sizeof(addr.sun_path) - 1, path);
        return -1;
    }
    snprintf(addr.sun_path, sizeof(addr.sun_path), "%s", path);
    struct stat st;
    if (lstat(path, &st) == 0) {
        if (!S_ISSOCK(st.st_mode)) {
            fprintf(stderr, "ns-avr: %s exists and is not a socket; not replacing it\n", path);
            return -1;
        }
        unlink(path);
    }
    listen_fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (listen_fd < 0 || bind(listen_fd, (struct sockaddr *)&addr, sizeof(addr)) < 0 ||
        listen(listen_fd, 4) < 0) {
        fprintf(stderr, "ns-avr: cannot listen on %s: %s\n", path, strerror(errno));
        return -1;
    }
    snprintf(sock_path, sizeof(sock_path), "%s", path);
    for (int i = 0; i < MAX_CLIENTS; i++)
        clients[i].fd = -1;
    (void)s;
    return 0;
}

void control_close(void)
{
    for (int i = 0; i < MAX_CLIENTS; i++)
        if (clients[i].fd >= 0)
            close(clients[i].fd);
    if (listen_fd >= 0) {
        close(listen_fd);
        unlink(sock_path);
    }
    listen_fd = -1;
}

int control_poll_fds(struct pollfd *fds, int max)
{
    int n = 0;
    if (listen_fd < 0)
        return 0;
    fds[n++] = (struct pollfd){listen_fd, POLLIN, 0};
    for (int i = 0; i < MAX_CLIENTS && n < max; i++)
        if (clients[i].fd >= 0)
            fds[n++] = (struct pollfd){clients[i].fd, POLLIN, 0};
    return n;
}

void control_service(sim_t *s, struct pollfd *fds, int n)
{
    for (int k = 0; k < n; k++) {
        if (!fds[k].revents)
            continue;
        if (fds[k].fd == listen_fd) {
            int fd = accept4(listen_fd, NULL, NULL, SOCK_CLOEXEC | SOCK_NONBLOCK);
            if (fd < 0)
                continue;
            int slot = -1;
            for (int i = 0; i < MAX_CLIENTS; i++)
                if (clients[i].fd < 0) {
                    slot = i;
                    break;
                }
            if (slot < 0) {
                close(fd);
                continue;
            }
            clients[slot].fd = fd;
            clients[slot].len = 0;
            continue;
        }
        client_t *c = NULL;
        for (int i = 0; i < MAX_CLIENTS; i++)
            if (clients[i].fd == fds[k].fd)
                c = &clients[i];
        if (!c)
            continue;
        ssize_t r = read(c->fd, c->buf + c->len, sizeof(c->buf) - 1 - c->len);
        if (r <= 0) {
            if (r < 0 && (errno == EAGAIN || errno == EINTR))
                continue;
            close(c->fd);
            c->fd = -1;
            continue;
        }
        c->len += r;
        char *start = c->buf, *nl;
        while (c->fd >= 0 && (nl = memchr(start, '\n', c->buf + c->len - start))) {
            *nl = 0;
            if (nl > start)
                handle_line(s, c, start);
            start = nl + 1;
        }
        if (c->fd < 0)
            continue;
        c->len -= start - c->buf;
        memmove(c->buf, start, c->len);
        if (c->len >= sizeof(c->buf) - 1) { /* a line longer than any request: drop the client */
            close(c->fd);
            c->fd = -1;
        }
    }
}
