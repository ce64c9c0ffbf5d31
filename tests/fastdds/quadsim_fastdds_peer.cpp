// quadsim_fastdds_peer: a small Fast DDS 2.9 peer of a `quadsim run` node, the way an rclcpp node
// on rmw_fastrtps (Jazzy's default RMW) sees it on the wire.
//
//   quadsim_fastdds_peer [--domain N] [--ns /quad] [--duration S] [--wait S] [--depth N]
//                        [--cmd T0:T1:MODE:U0,U1,U2,U3]... [--cmd-rate HZ] [--cmd-frame ID]
//                        [--cmd-best-effort] [--udp-only] [--dump DIR] [--security DIR]
//   quadsim_fastdds_peer --fleet N [--domain N] [--duration S] [--wait S] [--depth N] [--udp-only]
//
// * Subscribes to rt<ns>/pose (geometry_msgs::msg::dds_::PoseStamped_) with a reliable and a
//   best-effort reader, and to rt<ns>/imu (sensor_msgs::msg::dds_::Imu_) with a reliable one:
//   volatile, keep-last --depth (10: rclcpp's default QoS profile).
// * Waits (at most --wait s) until every reader has a sample; that instant (CLOCK_REALTIME) is
//   the start of the window, which lasts --duration s. Samples keep being taken for a short drain
//   after it.
// * Publishes quadsim_msgs::msg::dds_::Command_ on rt<ns>/cmd (reliable keep-last 10 like
//   rclcpp, or best-effort): each --cmd holds MODE/U from T0 to T1 s after the window start, sent
//   at --cmd-rate Hz, stamped with CLOCK_REALTIME, header.frame_id = --cmd-frame.
// * Prints one JSON line on stdout: per reader the counts, stamps, gaps, last sample and the
//   stamp-to-arrival latency; the commands sent. --dump DIR writes every sample as CSV.
//
// --fleet N: a reader of the node's fleet instead. Subscribes to every vehicle's pose, twist,
// odom and imu (rt/quad0/pose ... rt/quad{N-1}/imu; rt/quad/... for N = 1), reliable, volatile,
// keep-last --depth; counts the samples of each topic over a window of --duration s that starts
// once every reader has a sample; prints one JSON line: per topic the count in the window, the
// matched writers, the window's first/last header stamps and stamps that did not increase;
// totals, samples/s, and this process's CPU time over the window (getrusage). When some reader
// has no sample after --wait s, the window runs all the same ("error" says so; exit 3).
//
// The domain is --domain, else $ROS_DOMAIN_ID, else 0. Exit status 0, 2 on bad arguments, 3 when
// a reader got nothing within --wait s (the JSON line still comes, with "error").

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "geometry_msgsPubSubTypes.h"
#include "nav_msgsPubSubTypes.h"
#include "quadsim_msgsPubSubTypes.h"
#include "sensor_msgsPubSubTypes.h"

using namespace eprosima::fastdds::dds;

namespace {

constexpr int64_t NS_PER_MS = 1000000;
constexpr int64_t NS_PER_S = 1000000000;

int64_t realtime_ns() {
    timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return int64_t(ts.tv_sec) * NS_PER_S + ts.tv_nsec;
}

int64_t stamp_ns(const builtin_interfaces::msg::dds_::Time_& t) {
    return int64_t(t.sec()) * NS_PER_S + int64_t(t.nanosec());
}

std::string fmt_double(double v) {
    if (!std::isfinite(v)) return "null";
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (unsigned char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += char(c);
        } else if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += char(c);
        }
    }
    return out + "\"";
}

// One received sample: header stamp, the writer's source timestamp, arrival time
// (CLOCK_REALTIME) and up to 10 numbers.
struct Row {
    int64_t stamp;
    int64_t src;
    int64_t recv;
    std::array<double, 10> v;
};

// What one reader received, filled in by Fast DDS's listener thread.
struct Collected {
    std::string name;     // "pose", "pose_best_effort", "imu"
    std::string columns;  // CSV header of v
    std::mutex lock;
    std::vector<Row> rows;
    std::set<std::string> frame_ids;
    std::atomic<int> matched{0};
    std::atomic<int64_t> count{0};

    Collected(std::string n, std::string cols) : name(std::move(n)), columns(std::move(cols)) {
        rows.reserve(64 * 1024);
    }
    void add(const Row& r, const std::string& frame_id) {
        std::lock_guard<std::mutex> g(lock);
        rows.push_back(r);
        if (frame_ids.size() < 8) frame_ids.insert(frame_id);
        count.fetch_add(1);
    }
};

class PoseListener : public DataReaderListener {
  public:
    explicit PoseListener(Collected* c) : c_(c) {}
    void on_data_available(DataReader* reader) override {
        SampleInfo info;
        while (reader->take_next_sample(&msg_, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            const auto& p = msg_.pose().position();
            const auto& q = msg_.pose().orientation();
            Row r{stamp_ns(msg_.header().stamp()), info.source_timestamp.to_ns(), realtime_ns(),
                  {p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(), 0, 0, 0}};
            c_->add(r, msg_.header().frame_id());
        }
    }
    void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
        c_->matched = s.current_count;
    }

  private:
    Collected* c_;
    geometry_msgs::msg::dds_::PoseStamped_ msg_;
};

class ImuListener : public DataReaderListener {
  public:
    explicit ImuListener(Collected* c) : c_(c) {}
    void on_data_available(DataReader* reader) override {
        SampleInfo info;
        while (reader->take_next_sample(&msg_, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            const auto& q = msg_.orientation();
            const auto& w = msg_.angular_velocity();
            const auto& a = msg_.linear_acceleration();
            Row r{stamp_ns(msg_.header().stamp()), info.source_timestamp.to_ns(), realtime_ns(),
                  {q.w(), q.x(), q.y(), q.z(), w.x(), w.y(), w.z(), a.x(), a.y(), a.z()}};
            c_->add(r, msg_.header().frame_id());
        }
    }
    void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
        c_->matched = s.current_count;
    }

  private:
    Collected* c_;
    sensor_msgs::msg::dds_::Imu_ msg_;
};

class CmdListener : public DataWriterListener {
  public:
    std::atomic<int> matched{0};
    void on_publication_matched(DataWriter*, const PublicationMatchedStatus& s) override {
        matched = s.current_count;
    }
};

struct CmdPhase {
    double t0, t1;
    int mode;
    std::array<double, 4> u;
};

struct Options {
    int domain = -1;
    std::string ns = "/quad";
    double duration = 5.0;
    double wait = 15.0;
    double drain = 0.3;
    int depth = 10;
    std::vector<CmdPhase> cmds;
    double cmd_rate = 100.0;
    std::string cmd_frame = "fastdds";
    bool cmd_best_effort = false;
    bool udp_only = false;
    std::string dump;
    std::string security;  // an SROS2 enclave directory: DDS Security with its six files
    int fleet = 0;         // --fleet N: count every vehicle's state topics instead
    bool best_effort = false;  // --best-effort: fleet readers best-effort instead of reliable
    int socket_buffer = 0;  // --socket-buffer BYTES: UDP/SHM socket buffers (0: Fast DDS's default)
};

[[noreturn]] void usage(const std::string& why) {
    std::fprintf(stderr,
                 "quadsim_fastdds_peer: %s\n"
                 "usage: quadsim_fastdds_peer [--domain N] [--ns /quad] [--duration S] [--wait S]\n"
                 "       [--drain S] [--depth N] [--cmd T0:T1:MODE:U0,U1,U2,U3]...\n"
                 "       [--cmd-rate HZ] [--cmd-frame ID] [--cmd-best-effort] [--udp-only]\n"
                 "       [--dump DIR] [--security ENCLAVE_DIR]\n"
                 "       quadsim_fastdds_peer --fleet N [--domain N] [--duration S] [--wait S]\n"
                 "       [--depth N] [--best-effort] [--udp-only] [--socket-buffer BYTES]\n",
                 why.c_str());
    std::exit(2);
}

double parse_double(const std::string& s, const char* what) {
    char* end = nullptr;
    errno = 0;
    double v = std::strtod(s.c_str(), &end);
    if (errno || end == s.c_str() || *end != '\0' || !std::isfinite(v))
        usage(std::string("bad number for ") + what + ": '" + s + "'");
    return v;
}

CmdPhase parse_cmd(const std::string& spec) {
    // T0:T1:MODE:U0,U1,U2,U3
    std::vector<std::string> parts;
    std::stringstream ss(spec);
    std::string item;
    while (std::getline(ss, item, ':')) parts.push_back(item);
    if (parts.size() != 4) usage("--cmd wants T0:T1:MODE:U0,U1,U2,U3, got '" + spec + "'");
    CmdPhase c;
    c.t0 = parse_double(parts[0], "--cmd T0");
    c.t1 = parse_double(parts[1], "--cmd T1");
    c.mode = int(parse_double(parts[2], "--cmd MODE"));
    if (c.mode < 0 || c.mode > 255) usage("--cmd MODE must be 0..255");
    std::stringstream us(parts[3]);
    int i = 0;
    while (std::getline(us, item, ',')) {
        if (i >= 4) usage("--cmd wants exactly 4 values of u");
        c.u[i++] = parse_double(item, "--cmd U");
    }
    if (i != 4) usage("--cmd wants exactly 4 values of u");
    if (!(c.t1 > c.t0)) usage("--cmd wants T1 > T0");
    return c;
}

Options parse_args(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) usage("missing value after " + a);
            return argv[++i];
        };
        if (a == "--domain") o.domain = int(parse_double(next(), "--domain"));
        else if (a == "--ns") o.ns = next();
        else if (a == "--duration") o.duration = parse_double(next(), "--duration");
        else if (a == "--wait") o.wait = parse_double(next(), "--wait");
        else if (a == "--drain") o.drain = parse_double(next(), "--drain");
        else if (a == "--depth") o.depth = int(parse_double(next(), "--depth"));
        else if (a == "--cmd") o.cmds.push_back(parse_cmd(next()));
        else if (a == "--cmd-rate") o.cmd_rate = parse_double(next(), "--cmd-rate");
        else if (a == "--cmd-frame") o.cmd_frame = next();
        else if (a == "--cmd-best-effort") o.cmd_best_effort = true;
        else if (a == "--udp-only") o.udp_only = true;
        else if (a == "--dump") o.dump = next();
        else if (a == "--security") o.security = next();
        else if (a == "--best-effort") o.best_effort = true;
        else if (a == "--socket-buffer") o.socket_buffer = int(parse_double(next(), "--socket-buffer"));
        else if (a == "--fleet") {
            o.fleet = int(parse_double(next(), "--fleet"));
            if (o.fleet < 1) usage("--fleet must be >= 1");
        }
        else if (a == "-h" || a == "--help") usage("help");
        else usage("unknown argument '" + a + "'");
    }
    if (o.domain < 0) {
        const char* env = std::getenv("ROS_DOMAIN_ID");
        o.domain = (env && *env) ? int(parse_double(env, "$ROS_DOMAIN_ID")) : 0;
    }
    if (o.domain < 0 || o.domain > 232) usage("domain id must be 0..232");
    if (o.depth < 1) usage("--depth must be >= 1");
    if (!(o.cmd_rate > 0)) usage("--cmd-rate must be > 0");
    while (o.ns.size() > 1 && o.ns.back() == '/') o.ns.pop_back();
    if (o.ns == "/") o.ns.clear();
    if (!o.ns.empty() && o.ns[0] != '/') o.ns = "/" + o.ns;
    return o;
}

std::string percentile_us(std::vector<int64_t>& v, double q) {
    if (v.empty()) return "null";
    size_t k = size_t(std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    return fmt_double(double(v[k]) / 1000.0);
}

// Stats of one reader's samples (arrival order), as a JSON object.
std::string stats_json(Collected& c, int64_t w0, int64_t w1) {
    std::lock_guard<std::mutex> g(c.lock);
    const auto& rows = c.rows;
    int64_t non_increasing = 0, gaps = 0, missing = 0, off_grid = 0, max_step = 0;
    int64_t in_window = 0;
    std::vector<int64_t> lat, transport, node_delay;
    lat.reserve(rows.size());
    transport.reserve(rows.size());
    node_delay.reserve(rows.size());
    std::set<int64_t> uniq;
    for (size_t i = 0; i < rows.size(); ++i) {
        uniq.insert(rows[i].stamp);
        lat.push_back(rows[i].recv - rows[i].stamp);
        transport.push_back(rows[i].recv - rows[i].src);
        node_delay.push_back(rows[i].src - rows[i].stamp);
        if (rows[i].stamp >= w0 && rows[i].stamp < w1) ++in_window;
        if (i == 0) continue;
        int64_t d = rows[i].stamp - rows[i - 1].stamp;
        if (d <= 0) {
            ++non_increasing;
            continue;
        }
        if (d % NS_PER_MS != 0) ++off_grid;
        if (d > NS_PER_MS) {
            ++gaps;
            missing += d / NS_PER_MS - 1;
        }
        max_step = std::max(max_step, d);
    }
    std::ostringstream o;
    o << "{\"count\":" << rows.size() << ",\"unique\":" << uniq.size()
      << ",\"in_window\":" << in_window << ",\"matched_writers\":" << c.matched.load();
    if (!rows.empty()) {
        int64_t first = rows.front().stamp, last = rows.back().stamp;
        o << ",\"first_stamp_ns\":" << first << ",\"last_stamp_ns\":" << last
          << ",\"span_ticks\":" << (last - first) / NS_PER_MS + 1;
    }
    o << ",\"non_increasing\":" << non_increasing << ",\"gaps\":" << gaps
      << ",\"missing_in_gaps\":" << missing << ",\"off_grid\":" << off_grid
      << ",\"max_step_ms\":" << fmt_double(double(max_step) / NS_PER_MS);
    o << ",\"frame_ids\":[";
    bool first = true;
    for (const auto& f : c.frame_ids) {
        o << (first ? "" : ",") << json_string(f);
        first = false;
    }
    o << "]";
    // header.stamp -> arrival; the writer's source timestamp -> arrival (the DDS hop alone);
    // header.stamp -> source timestamp (inside the node).
    auto pct = [](std::vector<int64_t>& v) {
        return "{\"p50\":" + percentile_us(v, 0.5) + ",\"p99\":" + percentile_us(v, 0.99) +
               ",\"max\":" + percentile_us(v, 1.0) + "}";
    };
    o << ",\"latency_us\":" << pct(lat) << ",\"transport_latency_us\":" << pct(transport)
      << ",\"stamp_to_source_us\":" << pct(node_delay);
    if (!rows.empty()) {
        o << ",\"columns\":" << json_string(c.columns) << ",\"last\":[";
        for (size_t k = 0; k < rows.back().v.size(); ++k)
            o << (k ? "," : "") << fmt_double(rows.back().v[k]);
        o << "]";
    }
    o << "}";
    return o.str();
}

bool dump_csv(const std::string& dir, Collected& c) {
    std::string path = dir + "/" + c.name + ".csv";
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) {
        std::fprintf(stderr, "quadsim_fastdds_peer: cannot write %s: %s\n", path.c_str(),
                     std::strerror(errno));
        return false;
    }
    std::lock_guard<std::mutex> g(c.lock);
    std::fprintf(f, "stamp_ns,source_ns,recv_ns,%s\n", c.columns.c_str());
    for (const auto& r : c.rows) {
        std::fprintf(f, "%" PRId64 ",%" PRId64 ",%" PRId64, r.stamp, r.src, r.recv);
        for (double x : r.v) std::fprintf(f, ",%.17g", x);
        std::fputc('\n', f);
    }
    return std::fclose(f) == 0;
}

// ---- --fleet N: counting every vehicle's state topics -------------------------------------

// 0 before the window, 1 in it, 2 after it: the listeners count a sample in the window when
// this is 1 as they take it.
std::atomic<int> g_window{0};

// One topic's counts, filled in by Fast DDS's listener threads.
struct TopicCount {
    std::string topic;  // the ROS name, /quad0/pose
    std::mutex lock;
    std::atomic<int> matched{0};
    std::atomic<int64_t> total{0};  // every sample taken, window or not
    int64_t in_window = 0;
    int64_t first_stamp = 0, last_stamp = 0;  // header stamps of the window's first/last sample
    int64_t prev_stamp = 0;
    int64_t non_increasing = 0;  // in the window: a stamp not above the one before it

    void add(int64_t stamp) {
        total.fetch_add(1, std::memory_order_relaxed);
        if (g_window.load(std::memory_order_relaxed) != 1) return;
        std::lock_guard<std::mutex> g(lock);
        if (in_window == 0) first_stamp = stamp;
        else if (stamp <= prev_stamp) ++non_increasing;
        prev_stamp = last_stamp = stamp;
        ++in_window;
    }
};

template <class Msg>
class CountListener : public DataReaderListener {
  public:
    explicit CountListener(TopicCount* c) : c_(c) {}
    void on_data_available(DataReader* reader) override {
        SampleInfo info;
        while (reader->take_next_sample(&msg_, &info) == ReturnCode_t::RETCODE_OK)
            if (info.valid_data) c_->add(stamp_ns(msg_.header().stamp()));
    }
    void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
        c_->matched = s.current_count;
    }

  private:
    TopicCount* c_;
    Msg msg_;
};

double rusage_s(const timeval& t) { return double(t.tv_sec) + double(t.tv_usec) / 1e6; }

int run_fleet(DomainParticipant* dp, const Options& opt) {
    TypeSupport types[4] = {
        TypeSupport(new geometry_msgs::msg::dds_::PoseStamped_PubSubType()),
        TypeSupport(new geometry_msgs::msg::dds_::TwistStamped_PubSubType()),
        TypeSupport(new nav_msgs::msg::dds_::Odometry_PubSubType()),
        TypeSupport(new sensor_msgs::msg::dds_::Imu_PubSubType()),
    };
    const char* names[4] = {"pose", "twist", "odom", "imu"};
    for (auto& t : types) t.register_type(dp);

    DataReaderQos q = DATAREADER_QOS_DEFAULT;  // rclcpp's default profile, as above
    q.reliability().kind = opt.best_effort ? BEST_EFFORT_RELIABILITY_QOS : RELIABLE_RELIABILITY_QOS;
    q.durability().kind = VOLATILE_DURABILITY_QOS;
    q.history().kind = KEEP_LAST_HISTORY_QOS;
    q.history().depth = opt.depth;
    q.endpoint().history_memory_policy =
        eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;

    Subscriber* sub = dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    const int n = opt.fleet;
    std::vector<std::unique_ptr<TopicCount>> counts;
    std::vector<std::unique_ptr<DataReaderListener>> listeners;
    std::vector<DataReader*> readers;
    for (int v = 0; v < n; ++v) {
        const std::string ns = n == 1 ? "/quad" : "/quad" + std::to_string(v);
        for (int k = 0; k < 4; ++k) {
            auto c = std::make_unique<TopicCount>();
            c->topic = ns + "/" + names[k];
            Topic* topic = dp->create_topic("rt" + c->topic, types[k].get_type_name(),
                                            TOPIC_QOS_DEFAULT);
            DataReaderListener* l = nullptr;
            switch (k) {
                case 0: l = new CountListener<geometry_msgs::msg::dds_::PoseStamped_>(c.get()); break;
                case 1: l = new CountListener<geometry_msgs::msg::dds_::TwistStamped_>(c.get()); break;
                case 2: l = new CountListener<nav_msgs::msg::dds_::Odometry_>(c.get()); break;
                default: l = new CountListener<sensor_msgs::msg::dds_::Imu_>(c.get()); break;
            }
            listeners.emplace_back(l);
            DataReader* r = topic ? sub->create_datareader(topic, q, l) : nullptr;
            if (!r) {
                std::fprintf(stderr, "quadsim_fastdds_peer: cannot create the reader of %s\n",
                             c->topic.c_str());
                return 1;
            }
            readers.push_back(r);
            counts.push_back(std::move(c));
        }
    }
    std::fprintf(stderr, "quadsim_fastdds_peer: domain %d, fleet of %d: %zu readers\n",
                 opt.domain, n, readers.size());

    const int64_t t_created = realtime_ns();
    std::string error;
    for (;;) {
        bool all = true;
        for (auto& c : counts) all = all && c->total.load() > 0;
        if (all) break;
        if (realtime_ns() - t_created > int64_t(opt.wait * NS_PER_S)) {
            error = "no sample within --wait s on every reader";
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    rusage ru0, ru1;
    getrusage(RUSAGE_SELF, &ru0);
    const int64_t w0 = realtime_ns();
    g_window = 1;
    // For a caller that measures something else over the same window (benches/fleet_scale.py).
    // A reader still without a sample after --wait s does not stop the count: the window runs
    // anyway (what the others got is the measurement of an overloaded node), and exit is 3.
    std::fprintf(stderr, "quadsim_fastdds_peer: window starts\n");
    std::fflush(stderr);
    std::this_thread::sleep_for(std::chrono::nanoseconds(int64_t(opt.duration * NS_PER_S)));
    g_window = 2;
    const int64_t w1 = realtime_ns();
    getrusage(RUSAGE_SELF, &ru1);
    const double window_s = double(w1 - w0) / NS_PER_S;
    const double user_s = rusage_s(ru1.ru_utime) - rusage_s(ru0.ru_utime);
    const double sys_s = rusage_s(ru1.ru_stime) - rusage_s(ru0.ru_stime);

    for (auto* r : readers) sub->delete_datareader(r);

    int64_t total = 0, with_samples = 0, non_increasing = 0;
    std::ostringstream t;
    t << "{";
    for (size_t i = 0; i < counts.size(); ++i) {
        TopicCount& c = *counts[i];
        std::lock_guard<std::mutex> g(c.lock);
        total += c.in_window;
        with_samples += c.in_window > 0;
        non_increasing += c.non_increasing;
        t << (i ? "," : "") << json_string(c.topic) << ":{\"count\":" << c.in_window
          << ",\"taken\":" << c.total.load() << ",\"matched_writers\":" << c.matched.load()
          << ",\"non_increasing\":" << c.non_increasing;
        if (c.in_window)
            t << ",\"first_stamp_ns\":" << c.first_stamp << ",\"last_stamp_ns\":" << c.last_stamp;
        t << "}";
    }
    t << "}";
    std::ostringstream o;
    o << "{\"peer\":\"fastdds\",\"fastdds\":\"2.9\",\"mode\":\"fleet\",\"fleet\":" << n
      << ",\"domain\":" << opt.domain << ",\"depth\":" << opt.depth
      << ",\"udp_only\":" << (opt.udp_only ? "true" : "false")
      << ",\"reliable\":" << (opt.best_effort ? "false" : "true")
      << ",\"socket_buffer\":" << opt.socket_buffer
      << ",\"discovery_s\":" << fmt_double(double(w0 - t_created) / NS_PER_S)
      << ",\"window_start_ns\":" << w0 << ",\"window_end_ns\":" << w1
      << ",\"window_s\":" << fmt_double(window_s) << ",\"readers\":" << counts.size()
      << ",\"readers_with_samples\":" << with_samples << ",\"total\":" << total
      << ",\"samples_per_s\":" << fmt_double(double(total) / window_s)
      << ",\"per_topic_per_s\":" << fmt_double(double(total) / window_s / counts.size())
      << ",\"non_increasing\":" << non_increasing << ",\"cpu_user_s\":" << fmt_double(user_s)
      << ",\"cpu_sys_s\":" << fmt_double(sys_s)
      << ",\"cpu_pct\":" << fmt_double(100.0 * (user_s + sys_s) / window_s)
      << ",\"topics\":" << t.str();
    if (!error.empty()) o << ",\"error\":" << json_string(error);
    o << "}";
    std::printf("%s\n", o.str().c_str());
    std::fflush(stdout);
    dp->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(dp);
    return error.empty() ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
    const Options opt = parse_args(argc, argv);

    DomainParticipantQos pqos = PARTICIPANT_QOS_DEFAULT;
    pqos.name("quadsim_fastdds_peer");
    if (opt.udp_only) {
        // Without SHM: UDPv4 only (Fast DDS's default is SHM + UDPv4).
        pqos.transport().use_builtin_transports = false;
        pqos.transport().user_transports.push_back(
            std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
    }
    if (opt.socket_buffer > 0) {
        pqos.transport().listen_socket_buffer_size = uint32_t(opt.socket_buffer);
        pqos.transport().send_socket_buffer_size = uint32_t(opt.socket_buffer);
    }
    if (!opt.security.empty()) {
        // Fast DDS's builtin plugins from an SROS2 enclave, as rmw_fastrtps_cpp sets them.
        const std::string dir = "file://" + opt.security + "/";
        auto& props = pqos.properties().properties();
        auto set = [&](const std::string& k, const std::string& v) { props.emplace_back(k, v); };
        set("dds.sec.auth.plugin", "builtin.PKI-DH");
        set("dds.sec.auth.builtin.PKI-DH.identity_ca", dir + "identity_ca.cert.pem");
        set("dds.sec.auth.builtin.PKI-DH.identity_certificate", dir + "cert.pem");
        set("dds.sec.auth.builtin.PKI-DH.private_key", dir + "key.pem");
        set("dds.sec.access.plugin", "builtin.Access-Permissions");
        set("dds.sec.access.builtin.Access-Permissions.permissions_ca", dir + "permissions_ca.cert.pem");
        set("dds.sec.access.builtin.Access-Permissions.governance", dir + "governance.p7s");
        set("dds.sec.access.builtin.Access-Permissions.permissions", dir + "permissions.p7s");
        set("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
    }
    DomainParticipant* dp =
        DomainParticipantFactory::get_instance()->create_participant(opt.domain, pqos);
    if (!dp) {
        std::fprintf(stderr, "quadsim_fastdds_peer: cannot create a participant on domain %d\n",
                     opt.domain);
        return 1;
    }
    if (opt.fleet > 0) return run_fleet(dp, opt);

    TypeSupport pose_type(new geometry_msgs::msg::dds_::PoseStamped_PubSubType());
    TypeSupport imu_type(new sensor_msgs::msg::dds_::Imu_PubSubType());
    TypeSupport cmd_type(new quadsim_msgs::msg::dds_::Command_PubSubType());
    pose_type.register_type(dp);
    imu_type.register_type(dp);
    cmd_type.register_type(dp);

    const std::string pose_name = "rt" + opt.ns + "/pose";
    const std::string imu_name = "rt" + opt.ns + "/imu";
    const std::string cmd_name = "rt" + opt.ns + "/cmd";
    Topic* pose_topic = dp->create_topic(pose_name, pose_type.get_type_name(), TOPIC_QOS_DEFAULT);
    Topic* imu_topic = dp->create_topic(imu_name, imu_type.get_type_name(), TOPIC_QOS_DEFAULT);
    Topic* cmd_topic = dp->create_topic(cmd_name, cmd_type.get_type_name(), TOPIC_QOS_DEFAULT);
    if (!pose_topic || !imu_topic || !cmd_topic) {
        std::fprintf(stderr, "quadsim_fastdds_peer: cannot create the topics\n");
        return 1;
    }

    // rclcpp's default profile (what a plain rclcpp subscription on rmw_fastrtps asks for):
    // reliable, volatile, keep-last 10; rmw_fastrtps's memory policy.
    auto reader_qos = [&](bool reliable) {
        DataReaderQos q = DATAREADER_QOS_DEFAULT;
        q.reliability().kind = reliable ? RELIABLE_RELIABILITY_QOS : BEST_EFFORT_RELIABILITY_QOS;
        q.durability().kind = VOLATILE_DURABILITY_QOS;
        q.history().kind = KEEP_LAST_HISTORY_QOS;
        q.history().depth = opt.depth;
        q.endpoint().history_memory_policy =
            eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
        return q;
    };

    Collected pose_c("pose", "x,y,z,qw,qx,qy,qz,_7,_8,_9");
    Collected pose_be_c("pose_best_effort", "x,y,z,qw,qx,qy,qz,_7,_8,_9");
    Collected imu_c("imu", "qw,qx,qy,qz,wx,wy,wz,ax,ay,az");
    PoseListener pose_l(&pose_c), pose_be_l(&pose_be_c);
    ImuListener imu_l(&imu_c);
    CmdListener cmd_l;

    Subscriber* sub = dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    Publisher* pub = dp->create_publisher(PUBLISHER_QOS_DEFAULT);
    DataReader* pose_r = sub->create_datareader(pose_topic, reader_qos(true), &pose_l);
    DataReader* pose_be_r = sub->create_datareader(pose_topic, reader_qos(false), &pose_be_l);
    DataReader* imu_r = sub->create_datareader(imu_topic, reader_qos(true), &imu_l);

    DataWriterQos wq = DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind =
        opt.cmd_best_effort ? BEST_EFFORT_RELIABILITY_QOS : RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = VOLATILE_DURABILITY_QOS;
    wq.history().kind = KEEP_LAST_HISTORY_QOS;
    wq.history().depth = opt.cmd_best_effort ? 1 : 10;
    wq.endpoint().history_memory_policy =
        eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    DataWriter* cmd_w = pub->create_datawriter(cmd_topic, wq, &cmd_l);
    if (!pose_r || !pose_be_r || !imu_r || (!cmd_w && opt.security.empty())) {
        std::fprintf(stderr, "quadsim_fastdds_peer: cannot create the readers/writer\n");
        return 1;
    }
    // Secured, access control may refuse the command writer (an enclave allowed only to
    // subscribe): the peer goes on reading, and says so.
    if (!cmd_w)
        std::fprintf(stderr, "quadsim_fastdds_peer: the command writer was refused\n");

    std::fprintf(stderr, "quadsim_fastdds_peer: domain %d, %s %s, %s %s, %s %s\n", opt.domain,
                 pose_name.c_str(), pose_type.get_type_name().c_str(), imu_name.c_str(),
                 imu_type.get_type_name().c_str(), cmd_name.c_str(),
                 cmd_type.get_type_name().c_str());

    // Wait for the first sample on every reader.
    const int64_t t_created = realtime_ns();
    std::string error;
    while (pose_c.count == 0 || pose_be_c.count == 0 || imu_c.count == 0) {
        if (realtime_ns() - t_created > int64_t(opt.wait * NS_PER_S)) {
            error = "no sample within --wait s on every reader";
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const int64_t w0 = realtime_ns();
    const int64_t w1 = w0 + int64_t(opt.duration * NS_PER_S);
    const double discovery_s = double(w0 - t_created) / NS_PER_S;

    // The window: commands on schedule.
    int64_t sent = 0, write_errors = 0, first_sent = 0, last_sent = 0;
    int matched_at_first_send = -1;
    const auto period = std::chrono::nanoseconds(int64_t(NS_PER_S / opt.cmd_rate));
    auto next = std::chrono::steady_clock::now();
    quadsim_msgs::msg::dds_::Command_ cmd;
    cmd.header().frame_id(opt.cmd_frame);
    while (error.empty()) {
        int64_t now = realtime_ns();
        if (now >= w1) break;
        double t = double(now - w0) / NS_PER_S;
        for (const auto& c : opt.cmds) {
            if (t >= c.t0 && t < c.t1) {
                cmd.header().stamp().sec(int32_t(now / NS_PER_S));
                cmd.header().stamp().nanosec(uint32_t(now % NS_PER_S));
                cmd.mode(uint8_t(c.mode));
                cmd.u(c.u);
                if (matched_at_first_send < 0) matched_at_first_send = cmd_l.matched.load();
                if (cmd_w && cmd_w->write(&cmd)) {
                    if (!sent) first_sent = now;
                    last_sent = now;
                    ++sent;
                } else {
                    ++write_errors;
                }
                break;
            }
        }
        next += period;
        std::this_thread::sleep_until(next);
    }
    // The drain: samples in flight at the end of the window still arrive.
    if (error.empty())
        std::this_thread::sleep_for(std::chrono::nanoseconds(int64_t(opt.drain * NS_PER_S)));

    // Stop the readers before reading what they collected.
    sub->delete_datareader(pose_r);
    sub->delete_datareader(pose_be_r);
    sub->delete_datareader(imu_r);

    std::ostringstream o;
    o << "{\"peer\":\"fastdds\",\"fastdds\":\"2.9\",\"domain\":" << opt.domain
      << ",\"namespace\":" << json_string(opt.ns) << ",\"depth\":" << opt.depth
      << ",\"udp_only\":" << (opt.udp_only ? "true" : "false")
      << ",\"discovery_s\":" << fmt_double(discovery_s) << ",\"window_start_ns\":" << w0
      << ",\"window_end_ns\":" << w1 << ",\"types\":{\"pose\":"
      << json_string(pose_type.get_type_name()) << ",\"imu\":"
      << json_string(imu_type.get_type_name()) << ",\"cmd\":"
      << json_string(cmd_type.get_type_name()) << "}";
    o << ",\"pose\":" << stats_json(pose_c, w0, w1);
    o << ",\"pose_best_effort\":" << stats_json(pose_be_c, w0, w1);
    o << ",\"imu\":" << stats_json(imu_c, w0, w1);
    o << ",\"secured\":" << (opt.security.empty() ? "false" : "true");
    o << ",\"cmd\":{\"writer\":" << (cmd_w ? "true" : "false") << ",\"sent\":" << sent
      << ",\"write_errors\":" << write_errors
      << ",\"reliable\":" << (opt.cmd_best_effort ? "false" : "true")
      << ",\"frame_id\":" << json_string(opt.cmd_frame)
      << ",\"matched_readers\":" << cmd_l.matched.load()
      << ",\"matched_at_first_send\":" << matched_at_first_send;
    if (sent) o << ",\"first_sent_ns\":" << first_sent << ",\"last_sent_ns\":" << last_sent;
    o << "}";
    if (!error.empty()) o << ",\"error\":" << json_string(error);
    o << "}";
    std::printf("%s\n", o.str().c_str());
    std::fflush(stdout);

    bool dumped = true;
    if (!opt.dump.empty())
        dumped = dump_csv(opt.dump, pose_c) && dump_csv(opt.dump, pose_be_c) &&
                 dump_csv(opt.dump, imu_c);

    if (cmd_w) pub->delete_datawriter(cmd_w);
    dp->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(dp);
    if (!error.empty()) return 3;
    return dumped ? 0 : 1;
}
