// Copyright 2026 The tether_mpc authors
//
// Licensed under the Apache License, Version 2.0 (the "License");
// you may not use this file except in compliance with the License.
// You may obtain a copy of the License at
//
//     http://www.apache.org/licenses/LICENSE-2.0
//
// Unless required by applicable law or agreed to in writing, software
// distributed under the License is distributed on an "AS IS" BASIS,
// WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
// See the License for the specific language governing permissions and
// limitations under the License.

// tether_harness: the board firmware (an ATmega2560 ELF) run by simavr, paced to real time,
// for the nodes and the tests. Each UART is a pseudo-terminal whose slave is linked at the
// path given; the STEP/DIR/ENA pins (PA0, PA1, PA2: D22, D23, D24) are watched; an
// MS5837-30BA is modelled on TWI 0 (address 0x76: reset, PROM, D1/D2 conversions with their
// conversion time, ADC read), its raw readings set by the process that started the harness.
//
// Usage: tether_harness ELF [--uart0 LINK] [--uart1 LINK] [--prom C0,...,C6] [--absent]
//
// Standard output, one event a line, times in CPU cycles at 16 MHz:
//   S <cycle>            a STEP rising edge
//   D <cycle> <level>    DIR changed          E <cycle> <level>   ENA changed (1: released)
//   L <uart> <cycle> <text>   a line the host sent reached the UART (its newline)
//   B <cycle> <behind_ms>     the simulation fell behind real time (re-anchored)
//   P <uart> <cycle> 0|1      that UART's port unplugged / plugged back in
//   READY                     the pseudo-terminals are linked
// Standard input, one command a line: `V <d1> <d2>` the sensor's next raw readings,
// `A 0|1` the sensor absent (no ACK) or present, `C <c0> ... <c6>` a new PROM (a corrupt one
// for tests), `U <uart> <seconds>` unplug that UART's port for so long (the pseudo-terminal
// closed, the link removed; a new one linked after). End of input (the parent gone) ends the
// harness.

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_ioport.h>
#include <avr_twi.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>

#define FREQUENCY 16000000UL
#define SENSOR_ADDRESS 0x76

static avr_t *g_avr;
static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig) {
  (void)sig;
  g_stop = 1;
}
static FILE *g_events;

// ---- pins ----

static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  char which = *(const char *)param;
  if (which == 'S') {
    if (value) fprintf(g_events, "S %llu\n", (unsigned long long)g_avr->cycle);
  } else {
    fprintf(g_events, "%c %llu %u\n", which, (unsigned long long)g_avr->cycle, value ? 1 : 0);
  }
}

// ---- each UART on a pseudo-terminal ----

typedef struct {
  char uart;
  const char *link;
  int master, slave;      // -1 while unplugged
  int xon;                // the UART has room for input
  uint8_t in[4096];       // from the host, not yet given to the UART
  size_t in_len, in_at;
  char line[256];         // the host's line being received (for the L events)
  size_t line_len;
  double replug_at;       // wall time to plug back in (0: plugged)
  avr_irq_t *to_avr;
} port_t;

static port_t g_ports[2];

static int link_pty(const char *slave, const char *link) {
  char temporary[4096];
  snprintf(temporary, sizeof(temporary), "%s.tmp", link);
  unlink(temporary);
  if (symlink(slave, temporary) != 0 || rename(temporary, link) != 0) {
    fprintf(stderr, "tether_harness: cannot link %s to %s: %s\n", link, slave, strerror(errno));
    return -1;
  }
  return 0;
}

static int port_open(port_t *p) {
  char name[256];
  struct termios tio;
  if (openpty(&p->master, &p->slave, name, NULL, NULL) < 0) {
    fprintf(stderr, "tether_harness: cannot open a pty: %s\n", strerror(errno));
    return -1;
  }
  for (int i = 0; i < 2; ++i) {
    int fd = i ? p->slave : p->master;
    tcgetattr(fd, &tio);
    cfmakeraw(&tio);
    tcsetattr(fd, TCSANOW, &tio);
  }
  fcntl(p->master, F_SETFL, fcntl(p->master, F_GETFL) | O_NONBLOCK);
  p->in_len = p->in_at = 0;
  return link_pty(name, p->link);
}

static void port_close(port_t *p) {
  unlink(p->link);
  if (p->master >= 0) close(p->master);
  if (p->slave >= 0) close(p->slave);
  p->master = p->slave = -1;
}

static void on_uart_output(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  port_t *p = (port_t *)param;
  uint8_t byte = (uint8_t)value;
  if (p->master >= 0 && write(p->master, &byte, 1) < 0) {
    // nobody reading and the pty full: a real UART's bytes are lost too
  }
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)value;
  ((port_t *)param)->xon = 1;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)value;
  ((port_t *)param)->xon = 0;
}

static void note_byte(port_t *p, char c) {
  if (c == '\n') {
    p->line[p->line_len] = 0;
    for (size_t i = 0; i < p->line_len; ++i) {
      unsigned char b = (unsigned char)p->line[i];
      if (b < 0x20 || b >= 0x7f) p->line[i] = '?';
    }
    fprintf(g_events, "L %c %llu %s\n", p->uart, (unsigned long long)g_avr->cycle, p->line);
    p->line_len = 0;
  } else if (p->line_len < sizeof(p->line) - 1) {
    p->line[p->line_len++] = c;
  }
}

static int port_attach(port_t *p, char uart, const char *link) {
  memset(p, 0, sizeof(*p));
  p->uart = uart;
  p->link = link;
  p->master = p->slave = -1;
  uint32_t flags = 0;
  avr_ioctl(g_avr, AVR_IOCTL_UART_GET_FLAGS(uart), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;  // the bytes are ours, not simavr's console's
  avr_ioctl(g_avr, AVR_IOCTL_UART_SET_FLAGS(uart), &flags);
  avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUTPUT),
                          on_uart_output, p);
  avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XON),
                          on_xon, p);
  avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XOFF),
                          on_xoff, p);
  p->to_avr = avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_INPUT);
  return port_open(p);
}

static double wall_now(void);

static void port_serve(port_t *p) {
  if (!p->link) return;
  if (p->replug_at > 0) {
    if (wall_now() < p->replug_at) return;
    p->replug_at = 0;
    if (port_open(p) == 0) {
      fprintf(g_events, "P %c %llu 1\n", p->uart, (unsigned long long)g_avr->cycle);
    }
    return;
  }
  if (p->in_at == p->in_len) p->in_at = p->in_len = 0;
  if (p->master >= 0 && p->in_len < sizeof(p->in)) {
    ssize_t n = read(p->master, p->in + p->in_len, sizeof(p->in) - p->in_len);
    if (n > 0) p->in_len += (size_t)n;
  }
  while (p->xon && p->in_at < p->in_len) {
    uint8_t byte = p->in[p->in_at++];
    avr_raise_irq(p->to_avr, byte);
    note_byte(p, (char)byte);
  }
}

static void port_unplug(port_t *p, double seconds) {
  if (!p->link || p->replug_at > 0) return;
  port_close(p);
  p->line_len = 0;
  p->replug_at = wall_now() + seconds;
  fprintf(g_events, "P %c %llu 0\n", p->uart, (unsigned long long)g_avr->cycle);
}

// ---- the MS5837-30BA ----

typedef struct {
  avr_irq_t *irq;
  int present;
  int selected;          // 0, or the address byte of the current transfer
  uint16_t prom[8];
  uint32_t d1, d2;       // what the next conversions give
  int converting;        // 0 none, 1 D1, 2 D2
  uint64_t ready_at;     // cycle the conversion ends
  uint32_t result;       // the last finished conversion
  uint8_t out[3];        // what a read returns
  int out_len, out_at;
} ms5837_t;

static ms5837_t g_sensor;

// Typical conversion times (us) for OSR 256 .. 8192.
static const uint32_t kConversionUs[6] = {560, 1100, 2170, 4320, 8610, 17200};

static void sensor_command(ms5837_t *s, uint8_t cmd) {
  uint64_t now = g_avr->cycle;
  if (s->converting && now >= s->ready_at) {
    s->result = s->converting == 1 ? s->d1 : s->d2;
    s->converting = 0;
  }
  s->out_len = s->out_at = 0;
  if (cmd == 0x1E) {
    s->converting = 0;
    s->result = 0;
  } else if (cmd >= 0xA0 && cmd <= 0xAE) {
    uint16_t word = s->prom[(cmd - 0xA0) >> 1];
    s->out[0] = word >> 8;
    s->out[1] = word & 0xFF;
    s->out_len = 2;
  } else if ((cmd & 0xF0) == 0x40 || (cmd & 0xF0) == 0x50) {
    int osr = (cmd & 0x0F) >> 1;
    if (osr > 5) osr = 5;
    s->converting = (cmd & 0xF0) == 0x40 ? 1 : 2;
    s->ready_at = now + (uint64_t)kConversionUs[osr] * (FREQUENCY / 1000000UL);
    s->result = 0;
  } else if (cmd == 0x00) {
    // ADC read: the finished conversion, or 0 if none has finished (as the datasheet says).
    uint32_t value = s->converting ? 0 : s->result;
    s->out[0] = (value >> 16) & 0xFF;
    s->out[1] = (value >> 8) & 0xFF;
    s->out[2] = value & 0xFF;
    s->out_len = 3;
    s->result = 0;
  }
}

static void on_twi(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  ms5837_t *s = (ms5837_t *)param;
  avr_twi_msg_irq_t v;
  v.u.v = value;
  if (v.u.twi.msg & TWI_COND_STOP) s->selected = 0;
  if (v.u.twi.msg & TWI_COND_START) {
    s->selected = 0;
    if (s->present && (v.u.twi.addr >> 1) == SENSOR_ADDRESS) {
      s->selected = v.u.twi.addr;
      avr_raise_irq(s->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, s->selected, 1));
    }
  }
  if (!s->selected) return;
  if (v.u.twi.msg & TWI_COND_WRITE) {
    avr_raise_irq(s->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, s->selected, 1));
    sensor_command(s, v.u.twi.data);
  }
  if (v.u.twi.msg & TWI_COND_READ) {
    uint8_t data = s->out_at < s->out_len ? s->out[s->out_at] : 0;
    s->out_at++;
    avr_raise_irq(s->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, s->selected, data));
  }
}

static const char *g_sensor_irq_names[2] = {
    [TWI_IRQ_INPUT] = "8>ms5837.out",
    [TWI_IRQ_OUTPUT] = "32<ms5837.in",
};

static void sensor_attach(ms5837_t *s) {
  s->irq = avr_alloc_irq(&g_avr->irq_pool, 0, 2, g_sensor_irq_names);
  avr_irq_register_notify(s->irq + TWI_IRQ_OUTPUT, on_twi, s);
  avr_connect_irq(s->irq + TWI_IRQ_INPUT,
                  avr_io_getirq(g_avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
  avr_connect_irq(avr_io_getirq(g_avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                  s->irq + TWI_IRQ_OUTPUT);
}

static int parse_prom(const char *text, uint16_t prom[8]) {
  memset(prom, 0, 8 * sizeof(prom[0]));
  for (int i = 0; i < 7; ++i) {
    char *end;
    unsigned long word = strtoul(text, &end, 10);
    if (end == text || word > 0xFFFF) return -1;
    prom[i] = (uint16_t)word;
    text = end;
    while (*text == ',' || *text == ' ') ++text;
  }
  return 0;
}

// ---- commands from the parent ----

static int serve_stdin(void) {
  static char buffer[512];
  static size_t len = 0;
  struct pollfd fd = {0, POLLIN, 0};
  while (poll(&fd, 1, 0) > 0) {
    ssize_t n = read(0, buffer + len, sizeof(buffer) - 1 - len);
    if (n <= 0) return -1;  // the parent has gone
    len += (size_t)n;
    buffer[len] = 0;
    char *newline;
    while ((newline = strchr(buffer, '\n')) != NULL) {
      *newline = 0;
      unsigned long d1, d2;
      int present;
      if (sscanf(buffer, "V %lu %lu", &d1, &d2) == 2) {
        g_sensor.d1 = (uint32_t)d1;
        g_sensor.d2 = (uint32_t)d2;
      } else if (sscanf(buffer, "A %d", &present) == 1) {
        g_sensor.present = present;
      } else if (buffer[0] == 'U' && buffer[1] == ' ') {
        int uart = buffer[2] - '0';
        double seconds = atof(buffer + 3);
        if (uart == 0 || uart == 1) port_unplug(&g_ports[uart], seconds);
      } else if (buffer[0] == 'C' && buffer[1] == ' ') {
        parse_prom(buffer + 2, g_sensor.prom);
      }
      size_t used = (size_t)(newline - buffer) + 1;
      memmove(buffer, newline + 1, len - used + 1);
      len -= used;
    }
    if (len >= sizeof(buffer) - 1) len = 0;
  }
  return 0;
}

static double wall_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

int main(int argc, char **argv) {
  const char *elf = NULL, *links[2] = {NULL, NULL};
  // The datasheet's example calibration with its CRC nibble (tether_mpc.tools.emulator.PROM).
  const char *prom = NULL;
  int present = 1;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--uart0") && i + 1 < argc) {
      links[0] = argv[++i];
    } else if (!strcmp(argv[i], "--uart1") && i + 1 < argc) {
      links[1] = argv[++i];
    } else if (!strcmp(argv[i], "--prom") && i + 1 < argc) {
      prom = argv[++i];
    } else if (!strcmp(argv[i], "--absent")) {
      present = 0;
    } else if (argv[i][0] != '-' && !elf) {
      elf = argv[i];
    } else {
      fprintf(stderr, "usage: %s ELF [--uart0 LINK] [--uart1 LINK] [--prom C0,...,C6] "
              "[--absent]\n", argv[0]);
      return 2;
    }
  }
  if (!elf) {
    fprintf(stderr, "tether_harness: no ELF given\n");
    return 2;
  }
  // The events on the real standard output; simavr's own messages go to standard error.
  g_events = fdopen(dup(1), "w");
  dup2(2, 1);
  setvbuf(g_events, NULL, _IOFBF, 1 << 16);

  elf_firmware_t firmware;
  memset(&firmware, 0, sizeof(firmware));
  if (elf_read_firmware(elf, &firmware) != 0) {
    fprintf(stderr, "tether_harness: cannot read %s\n", elf);
    return 1;
  }
  strcpy(firmware.mmcu, "atmega2560");
  firmware.frequency = FREQUENCY;
  g_avr = avr_make_mcu_by_name(firmware.mmcu);
  if (!g_avr) {
    fprintf(stderr, "tether_harness: simavr has no atmega2560\n");
    return 1;
  }
  avr_init(g_avr);
  avr_load_firmware(g_avr, &firmware);

  static const char kNames[3] = {'S', 'D', 'E'};
  for (int pin = 0; pin < 3; ++pin) {
    avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_IOPORT_GETIRQ('A'), pin), on_pin,
                            (void *)&kNames[pin]);
  }
  memset(&g_sensor, 0, sizeof(g_sensor));
  g_sensor.present = present;
  if (parse_prom(prom ? prom : "8192,34982,36352,20328,22354,26646,26146", g_sensor.prom)) {
    fprintf(stderr, "tether_harness: --prom needs 7 words\n");
    return 2;
  }
  g_sensor.d1 = 4958179;
  g_sensor.d2 = 6815414;
  sensor_attach(&g_sensor);

  for (int u = 0; u < 2; ++u) {
    if (links[u] && port_attach(&g_ports[u], (char)('0' + u), links[u])) return 1;
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  signal(SIGPIPE, SIG_IGN);
  fprintf(g_events, "READY\n");
  fflush(g_events);

  double start = wall_now();
  uint64_t anchor = 0;
  uint64_t next_check = 0;
  const uint64_t slice = FREQUENCY / 2000;  // pace every 0.5 ms of simulated time
  for (;;) {
    int state = avr_run(g_avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "tether_harness: the firmware stopped (state %d)\n", state);
      break;
    }
    if (g_avr->cycle < next_check) continue;
    next_check = g_avr->cycle + slice;
    fflush(g_events);
    if (g_stop || serve_stdin()) break;
    port_serve(&g_ports[0]);
    port_serve(&g_ports[1]);
    double simulated = (double)(g_avr->cycle - anchor) / FREQUENCY;
    double ahead = simulated - (wall_now() - start);
    if (ahead > 0) {
      struct timespec pause = {0, (long)(ahead * 1e9)};
      nanosleep(&pause, NULL);
    } else if (ahead < -0.2) {
      fprintf(g_events, "B %llu %.0f\n", (unsigned long long)g_avr->cycle, -ahead * 1000);
      start = wall_now();
      anchor = g_avr->cycle;
    }
  }
  for (int u = 0; u < 2; ++u) {
    if (links[u]) port_close(&g_ports[u]);
  }
  fflush(g_events);
  return 0;
}
