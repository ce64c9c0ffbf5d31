// fleet_reader: a Cyclone DDS 0.10 reader of a `quadsim run` node's fleet, for
// benches/fleet_scale.py: the fleet mode of tests/fastdds/quadsim_fastdds_peer.cpp (same options,
// same JSON line, same behaviour), lighter per sample.
//
//   fleet_reader --fleet N [--domain N] [--duration S] [--wait S] [--depth N] [--best-effort]
//                [--udp-only] [--socket-buffer BYTES]
//
// * One participant. Subscribes to every vehicle's pose, twist, odom and imu (rt/quad0/pose ...
//   rt/quad{N-1}/imu; rt/quad/... for N = 1; geometry_msgs::msg::dds_::PoseStamped_,
//   ::TwistStamped_, nav_msgs::msg::dds_::Odometry_, sensor_msgs::msg::dds_::Imu_), reliable
//   (--best-effort: best-effort), volatile, keep-last --depth (10, rclcpp's default profile).
// * Each reader's on_data_available listener (run by Cyclone's receive thread that delivers the
//   sample) takes everything there is, in batches into samples that thread keeps, and counts it
//   there: no lock, one atomic add per batch.
// * Counts the samples of each topic over a window of --duration s that starts once every reader
//   has a sample ("window starts" on stderr); prints one JSON line: per topic the count in the
//   window, all taken, the matched writers, the window's first/last header stamps and the
//   stamps that did not increase; totals, samples/s, and this process's CPU time over the window
//   (getrusage). When some reader has no sample after --wait s, the window runs all the same
//   ("error" says so; exit 3).
// * Cyclone is configured by $CYCLONEDDS_URI; unset, this sets it to the loopback interface (lo),
//   Cyclone's defaults otherwise (multicast as the interface allows), as tests/python/quadsim_dds's
//   peer runs in tests/isolated. --socket-buffer BYTES appends
//   Internal/Socket{Receive,Send}BufferSize min=BYTES (0: Cyclone's defaults).
// * --udp-only is accepted for the Fast DDS peer's sake: Cyclone uses UDP alone here anyway.
//
// The domain is --domain, else $ROS_DOMAIN_ID, else 0. Exit status 0, 1 when DDS setup fails, 2 on
// bad arguments, 3 when a reader got nothing within --wait s (the JSON line still comes).

#define _GNU_SOURCE
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "dds/dds.h"
#include "dds/version.h"
#include "geometry_msgs.h"
#include "nav_msgs.h"
#include "sensor_msgs.h"

#define NS_PER_S INT64_C(1000000000)
#define BATCH 64

// Every type starts with its header: the stamp is read through that.
_Static_assert(offsetof(geometry_msgs_msg_dds__PoseStamped_, header) == 0, "header first");
_Static_assert(offsetof(geometry_msgs_msg_dds__TwistStamped_, header) == 0, "header first");
_Static_assert(offsetof(nav_msgs_msg_dds__Odometry_, header) == 0, "header first");
_Static_assert(offsetof(sensor_msgs_msg_dds__Imu_, header) == 0, "header first");

static const char *const NAMES[4] = {"pose", "twist", "odom", "imu"};
static const dds_topic_descriptor_t *const TYPES[4] = {
    &geometry_msgs_msg_dds__PoseStamped__desc,
    &geometry_msgs_msg_dds__TwistStamped__desc,
    &nav_msgs_msg_dds__Odometry__desc,
    &sensor_msgs_msg_dds__Imu__desc,
};

// 0 before the window, 1 in it, 2 after it: a listener counts a sample in the window when this
// is 1 as it takes it.
static atomic_int g_window;

// One topic's counts. Cyclone runs one reader's listener at a time, so the listener alone writes
// the plain fields; main reads them after deleting the readers (which waits for listeners).
struct topic_count {
    char topic[48];  // the ROS name, /quad0/pose
    int kind;        // index into NAMES/TYPES
    atomic_int matched;
    atomic_int_fast64_t total;  // every sample taken, window or not
    int64_t in_window;
    int64_t first_stamp, last_stamp;  // header stamps of the window's first/last sample
    int64_t prev_stamp;
    int64_t non_increasing;  // in the window: a stamp not above the one before it
};

struct options {
    int domain;
    double duration, wait;
    int depth;
    int fleet;
    bool best_effort, udp_only;
    long socket_buffer;
};

static int64_t realtime_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * NS_PER_S + ts.tv_nsec;
}

static double rusage_s(struct timeval t) { return (double)t.tv_sec + (double)t.tv_usec / 1e6; }

static void usage(const char *why) {
    fprintf(stderr,
            "fleet_reader: %s\n"
            "usage: fleet_reader --fleet N [--domain N] [--duration S] [--wait S] [--depth N]\n"
            "       [--best-effort] [--udp-only] [--socket-buffer BYTES]\n",
            why);
    exit(2);
}

static double parse_double(const char *s, const char *what) {
    char *end = NULL;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end != '\0' || !isfinite(v)) {
        char buf[200];
        snprintf(buf, sizeof buf, "bad number for %s: '%s'", what, s);
        usage(buf);
    }
    return v;
}

static struct options parse_args(int argc, char **argv) {
    struct options o = {.domain = -1, .duration = 5.0, .wait = 15.0, .depth = 10};
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = NULL;
        bool takes_value = strcmp(a, "--domain") == 0 || strcmp(a, "--duration") == 0 ||
                           strcmp(a, "--wait") == 0 || strcmp(a, "--depth") == 0 ||
                           strcmp(a, "--fleet") == 0 || strcmp(a, "--socket-buffer") == 0;
        if (takes_value) {
            if (i + 1 >= argc) {
                char buf[100];
                snprintf(buf, sizeof buf, "missing value after %s", a);
                usage(buf);
            }
            v = argv[++i];
        }
        if (strcmp(a, "--domain") == 0) o.domain = (int)parse_double(v, a);
        else if (strcmp(a, "--duration") == 0) o.duration = parse_double(v, a);
        else if (strcmp(a, "--wait") == 0) o.wait = parse_double(v, a);
        else if (strcmp(a, "--depth") == 0) o.depth = (int)parse_double(v, a);
        else if (strcmp(a, "--socket-buffer") == 0) o.socket_buffer = (long)parse_double(v, a);
        else if (strcmp(a, "--fleet") == 0) {
            o.fleet = (int)parse_double(v, a);
            if (o.fleet < 1) usage("--fleet must be >= 1");
        } else if (strcmp(a, "--best-effort") == 0) o.best_effort = true;
        else if (strcmp(a, "--udp-only") == 0) o.udp_only = true;
        else if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) usage("help");
        else {
            char buf[200];
            snprintf(buf, sizeof buf, "unknown argument '%s'", a);
            usage(buf);
        }
    }
    if (o.fleet < 1) usage("--fleet N is required (this reader has no other mode)");
    if (o.domain < 0) {
        const char *env = getenv("ROS_DOMAIN_ID");
        o.domain = (env && *env) ? (int)parse_double(env, "$ROS_DOMAIN_ID") : 0;
    }
    if (o.domain < 0 || o.domain > 232) usage("domain id must be 0..232");
    if (o.depth < 1) usage("--depth must be >= 1");
    if (o.socket_buffer < 0) usage("--socket-buffer must be >= 0");
    return o;
}

// Samples to take into: BATCH of each type per Cyclone thread that runs listeners, allocated on
// its first call and reused (strings too). Not a loan: returning a loan zeroes the reader's whole
// loan buffer (BATCH samples, 700 B each for odom) at every take, which cost more than all the
// rest of the reader.
static _Thread_local void *tl_samples[4][BATCH];

static void **samples_of(int kind) {
    void **s = tl_samples[kind];
    if (s[0] == NULL) {
        const size_t size = TYPES[kind]->m_size;
        char *block = calloc(BATCH, size);
        if (!block) {
            fprintf(stderr, "fleet_reader: out of memory\n");
            abort();
        }
        for (int i = 0; i < BATCH; ++i) s[i] = block + (size_t)i * size;
    }
    return s;
}

static void on_data_available(dds_entity_t rd, void *arg) {
    struct topic_count *c = arg;
    void **samples = samples_of(c->kind);
    dds_sample_info_t infos[BATCH];
    for (;;) {
        dds_return_t n = dds_take(rd, samples, infos, BATCH, BATCH);
        if (n <= 0) return;
        int64_t valid = 0;
        const bool window = atomic_load_explicit(&g_window, memory_order_relaxed) == 1;
        for (dds_return_t i = 0; i < n; ++i) {
            if (!infos[i].valid_data) continue;
            ++valid;
            if (!window) continue;
            const std_msgs_msg_dds__Header_ *h = samples[i];
            const int64_t stamp = (int64_t)h->stamp.sec * NS_PER_S + (int64_t)h->stamp.nanosec;
            if (c->in_window == 0) c->first_stamp = stamp;
            else if (stamp <= c->prev_stamp) ++c->non_increasing;
            c->prev_stamp = c->last_stamp = stamp;
            ++c->in_window;
        }
        atomic_fetch_add_explicit(&c->total, valid, memory_order_relaxed);
        if (n < BATCH) return;
    }
}

static void on_subscription_matched(dds_entity_t rd, const dds_subscription_matched_status_t s,
                                    void *arg) {
    (void)rd;
    struct topic_count *c = arg;
    atomic_store(&c->matched, (int)s.current_count);
}

static void json_string(FILE *f, const char *s) {
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; ++p) {
        if (*p == '"' || *p == '\\') fprintf(f, "\\%c", *p);
        else if (*p < 0x20) fprintf(f, "\\u%04x", *p);
        else fputc(*p, f);
    }
    fputc('"', f);
}

static void json_double(FILE *f, double v) {
    if (isfinite(v)) fprintf(f, "%.17g", v);
    else fputs("null", f);
}

// $CYCLONEDDS_URI: the loopback interface unless the caller configured Cyclone; the socket
// buffers of --socket-buffer on top of either.
static void configure_cyclone(const struct options *o) {
    const char *uri = getenv("CYCLONEDDS_URI");
    char buf[1024] = "";
    if (uri && *uri) snprintf(buf, sizeof buf, "%s", uri);
    else
        snprintf(buf, sizeof buf,
                 "<CycloneDDS><Domain id=\"any\"><General><Interfaces>"
                 "<NetworkInterface name=\"lo\"/></Interfaces></General></Domain></CycloneDDS>");
    if (o->socket_buffer > 0) {
        size_t len = strlen(buf);
        snprintf(buf + len, sizeof buf - len,
                 ",<CycloneDDS><Domain id=\"any\"><Internal>"
                 "<SocketReceiveBufferSize min=\"%ldB\"/><SocketSendBufferSize min=\"%ldB\"/>"
                 "</Internal></Domain></CycloneDDS>",
                 o->socket_buffer, o->socket_buffer);
    }
    setenv("CYCLONEDDS_URI", buf, 1);
}

int main(int argc, char **argv) {
    const struct options opt = parse_args(argc, argv);
    configure_cyclone(&opt);

    dds_qos_t *pq = dds_create_qos();
    dds_qset_entity_name(pq, "fleet_reader");
    dds_entity_t dp = dds_create_participant((dds_domainid_t)opt.domain, pq, NULL);
    dds_delete_qos(pq);
    if (dp < 0) {
        fprintf(stderr, "fleet_reader: cannot create a participant on domain %d: %s\n",
                opt.domain, dds_strretcode(dp));
        return 1;
    }

    // rclcpp's default profile, as the Fast DDS peer asks for it.
    dds_qos_t *q = dds_create_qos();
    if (opt.best_effort) dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
    else dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, opt.depth);

    const int n = opt.fleet;
    const size_t nreaders = (size_t)n * 4;
    struct topic_count *counts = calloc(nreaders, sizeof *counts);
    dds_entity_t *readers = calloc(nreaders, sizeof *readers);
    dds_entity_t sub = dds_create_subscriber(dp, NULL, NULL);
    if (!counts || !readers || sub < 0) {
        fprintf(stderr, "fleet_reader: cannot create the subscriber\n");
        return 1;
    }
    for (int v = 0; v < n; ++v) {
        for (int k = 0; k < 4; ++k) {
            struct topic_count *c = &counts[v * 4 + k];
            c->kind = k;
            if (n == 1) snprintf(c->topic, sizeof c->topic, "/quad/%s", NAMES[k]);
            else snprintf(c->topic, sizeof c->topic, "/quad%d/%s", v, NAMES[k]);
            char name[64];
            snprintf(name, sizeof name, "rt%s", c->topic);
            dds_entity_t topic = dds_create_topic(dp, TYPES[k], name, NULL, NULL);
            dds_listener_t *l = dds_create_listener(c);
            dds_lset_data_available_arg(l, on_data_available, c, true);
            dds_lset_subscription_matched_arg(l, on_subscription_matched, c, true);
            dds_entity_t r = topic < 0 ? topic : dds_create_reader(sub, topic, q, l);
            dds_delete_listener(l);
            if (r < 0) {
                fprintf(stderr, "fleet_reader: cannot create the reader of %s: %s\n", c->topic,
                        dds_strretcode(r));
                return 1;
            }
            readers[v * 4 + k] = r;
        }
    }
    dds_delete_qos(q);
    fprintf(stderr, "fleet_reader: Cyclone DDS %s, domain %d, fleet of %d: %zu readers\n",
            DDS_VERSION, opt.domain, n, nreaders);

    const int64_t t_created = realtime_ns();
    const char *error = NULL;
    for (;;) {
        bool all = true;
        for (size_t i = 0; i < nreaders && all; ++i)
            all = atomic_load_explicit(&counts[i].total, memory_order_relaxed) > 0;
        if (all) break;
        if (realtime_ns() - t_created > (int64_t)(opt.wait * NS_PER_S)) {
            error = "no sample within --wait s on every reader";
            break;
        }
        dds_sleepfor(DDS_MSECS(5));
    }
    struct rusage ru0, ru1;
    getrusage(RUSAGE_SELF, &ru0);
    const int64_t w0 = realtime_ns();
    atomic_store(&g_window, 1);
    // For a caller that measures something else over the same window (benches/fleet_scale.py).
    // A reader still without a sample after --wait s does not stop the count: the window runs
    // anyway (what the others got is the measurement of an overloaded node), and exit is 3.
    fprintf(stderr, "fleet_reader: window starts\n");
    fflush(stderr);
    dds_sleepfor((dds_duration_t)(opt.duration * NS_PER_S));
    atomic_store(&g_window, 2);
    const int64_t w1 = realtime_ns();
    getrusage(RUSAGE_SELF, &ru1);
    const double window_s = (double)(w1 - w0) / NS_PER_S;
    const double user_s = rusage_s(ru1.ru_utime) - rusage_s(ru0.ru_utime);
    const double sys_s = rusage_s(ru1.ru_stime) - rusage_s(ru0.ru_stime);

    // Deleting a reader waits for its listener: the counts are final after this.
    for (size_t i = 0; i < nreaders; ++i) dds_delete(readers[i]);

    int64_t total = 0, with_samples = 0, non_increasing = 0;
    for (size_t i = 0; i < nreaders; ++i) {
        total += counts[i].in_window;
        with_samples += counts[i].in_window > 0;
        non_increasing += counts[i].non_increasing;
    }
    FILE *f = stdout;
    fprintf(f,
            "{\"peer\":\"cyclonedds\",\"cyclonedds\":\"%s\",\"mode\":\"fleet\",\"fleet\":%d"
            ",\"domain\":%d,\"depth\":%d,\"udp_only\":true,\"reliable\":%s"
            ",\"socket_buffer\":%ld,\"discovery_s\":",
            DDS_VERSION, n, opt.domain, opt.depth, opt.best_effort ? "false" : "true",
            opt.socket_buffer);
    json_double(f, (double)(w0 - t_created) / NS_PER_S);
    fprintf(f, ",\"window_start_ns\":%" PRId64 ",\"window_end_ns\":%" PRId64 ",\"window_s\":", w0,
            w1);
    json_double(f, window_s);
    fprintf(f, ",\"readers\":%zu,\"readers_with_samples\":%" PRId64 ",\"total\":%" PRId64,
            nreaders, with_samples, total);
    fputs(",\"samples_per_s\":", f);
    json_double(f, (double)total / window_s);
    fputs(",\"per_topic_per_s\":", f);
    json_double(f, (double)total / window_s / (double)nreaders);
    fprintf(f, ",\"non_increasing\":%" PRId64 ",\"cpu_user_s\":", non_increasing);
    json_double(f, user_s);
    fputs(",\"cpu_sys_s\":", f);
    json_double(f, sys_s);
    fputs(",\"cpu_pct\":", f);
    json_double(f, 100.0 * (user_s + sys_s) / window_s);
    fputs(",\"topics\":{", f);
    for (size_t i = 0; i < nreaders; ++i) {
        const struct topic_count *c = &counts[i];
        if (i) fputc(',', f);
        json_string(f, c->topic);
        fprintf(f,
                ":{\"count\":%" PRId64 ",\"taken\":%" PRId64 ",\"matched_writers\":%d"
                ",\"non_increasing\":%" PRId64,
                c->in_window, (int64_t)atomic_load(&c->total), atomic_load(&c->matched),
                c->non_increasing);
        if (c->in_window)
            fprintf(f, ",\"first_stamp_ns\":%" PRId64 ",\"last_stamp_ns\":%" PRId64,
                    c->first_stamp, c->last_stamp);
        fputc('}', f);
    }
    fputc('}', f);
    if (error) {
        fputs(",\"error\":", f);
        json_string(f, error);
    }
    fputs("}\n", f);
    fflush(f);
    dds_delete(dp);
    free(counts);
    free(readers);
    return error ? 3 : 0;
}
