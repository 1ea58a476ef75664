// Python binding (nanobind) of the FRI core: drake_energy_ctrl.stations.fri._core.
// Arrays cross as bytes of float64 (numpy.frombuffer on the Python side), so
// the binding needs no numpy headers; every call that waits releases the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <arpa/inet.h>

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core.hpp"
#include "robot_clock.hpp"

namespace nb = nanobind;
using namespace fri_core;

namespace {

const char* const kRecordNames[] = {
    "arrival_time", "reply_time", "sequence_counter", "reply_sequence_counter", "disposition",
    "session_state", "quality", "robot_time", "command_age", "gate", "watchdog", "size", "decode_error"};
const char* const kSnapshotNames[] = {
    "robot_time", "sequence_counter", "session_state", "quality", "send_period_ms", "receive_multiplier",
    "arrival_time", "has_ipo", "gate"};
const char* const kVectors[] = {"q", "tau", "tau_ext", "ipo", "sent"};
const char* const kSnapshotVectors[] = {"q", "v", "tau", "tau_ext", "ipo", "sent"};

Protocol protocol_of(int p) {
  if (p < 0 || p > 2) throw std::invalid_argument("protocol must be 0 (fri1), 1 (fri2.5) or 2 (fri2.7)");
  return Protocol(p);
}

void copy7(const std::vector<double>& v, double* out, const char* name) {
  if (v.empty()) return;
  if (v.size() != size_t(kJoints))
    throw std::invalid_argument(std::string(name) + " must have 7 values");
  for (int i = 0; i < kJoints; ++i) out[i] = v[i];
}

Config make_config(int protocol, double send_period, const std::vector<double>& max_torque, double max_torque_step,
                   double torque_ramp_time, int min_quality, double max_command_age, double fade_time,
                   int fade_out_cycles, bool position_from_measured, double position_filter_cutoff,
                   double velocity_filter_cutoff, const std::vector<double>& lower, const std::vector<double>& upper,
                   const std::vector<double>& speed, int reanchor_cycles, double late_factor,
                   double await_command = 0.0) {
  Config c;
  c.await_command = await_command;
  c.protocol = protocol_of(protocol);
  if (!(send_period > 0)) throw std::invalid_argument("send_period must be > 0 s");
  if (!(max_torque_step > 0)) throw std::invalid_argument("max_torque_step must be > 0 N m");
  if (!(max_command_age > 0)) throw std::invalid_argument("max_command_age must be > 0 s");
  if (!(fade_time >= 0)) throw std::invalid_argument("fade_time must be >= 0 s");
  c.send_period = send_period;
  copy7(max_torque, c.max_torque, "max_torque");
  c.max_torque_step = max_torque_step;
  c.torque_ramp_time = torque_ramp_time;
  c.min_quality = min_quality;
  c.max_command_age = max_command_age;
  c.fade_time = fade_time;
  c.fade_out_cycles = fade_out_cycles;
  c.position_from_measured = position_from_measured;
  c.position_filter_cutoff = position_filter_cutoff;
  c.velocity_filter_cutoff = velocity_filter_cutoff;
  copy7(lower, c.lower, "lower");
  copy7(upper, c.upper, "upper");
  copy7(speed, c.speed, "speed");
  for (double s : c.speed) if (!(s > 0)) { for (double& t : c.speed) t = 1e300; break; }
  c.reanchor_cycles = reanchor_cycles;
  c.late_factor = late_factor;
  return c;
}

nb::bytes as_bytes(const void* p, size_t n) { return nb::bytes(static_cast<const char*>(p), n); }

nb::object decode(int protocol, nb::bytes data) {
  static thread_local Monitoring m;
  DecodeError e = decode_monitoring(protocol_of(protocol), reinterpret_cast<const uint8_t*>(data.c_str()),
                                    data.size(), &m);
  if (e != DecodeError::kNone) return nb::make_tuple(std::string(decode_error_name(e)), nb::none());
  nb::dict d;
  d["sequence_counter"] = m.sequence_counter;
  d["reflected_sequence_counter"] = m.reflected_sequence_counter;
  d["message_identifier"] = m.message_identifier;
  auto opt = [&](const char* k, bool has, nb::object v) { d[k] = has ? v : nb::none(); };
  opt("session_state", m.has_connection, nb::int_(m.session_state));
  opt("quality", m.has_connection, nb::int_(m.quality));
  opt("send_period_ms", m.has_send_period, nb::int_(m.send_period_ms));
  opt("receive_multiplier", m.has_receive_multiplier, nb::int_(m.receive_multiplier));
  opt("number_of_joints", m.has_number_of_joints, nb::int_(m.number_of_joints));
  opt("safety_state", m.has_safety_state, nb::int_(m.safety_state));
  opt("operation_mode", m.has_operation_mode, nb::int_(m.operation_mode));
  opt("control_mode", m.has_control_mode, nb::int_(m.control_mode));
  nb::list drives;
  for (int i = 0; i < m.drive_state_count; ++i) drives.append(int(m.drive_states[i]));
  d["drive_states"] = nb::tuple(drives);
  const std::pair<const char*, const Joints*> js[] = {
      {"measured_joint_position", &m.measured_q}, {"measured_torque", &m.measured_tau},
      {"commanded_joint_position", &m.commanded_q}, {"commanded_torque", &m.commanded_tau},
      {"external_torque", &m.external_tau}, {"ipo_joint_position", &m.ipo_q}};
  for (auto& [k, j] : js) opt(k, j->present, as_bytes(j->value, sizeof j->value));
  opt("external_force", m.has_external_force, as_bytes(m.external_force, sizeof m.external_force));
  opt("timestamp", m.has_timestamp, nb::make_tuple(m.ts_sec, m.ts_nsec));
  opt("client_command_mode", m.has_client_command_mode, nb::int_(m.client_command_mode));
  opt("overlay_type", m.has_overlay_type, nb::int_(m.overlay_type));
  opt("tracking_performance", m.has_tracking, nb::float_(m.tracking_performance));
  return nb::make_tuple(std::string("none"), d);
}

nb::bytes encode(int protocol, uint32_t seq, uint32_t refl, std::optional<std::vector<double>> position,
                 std::optional<std::vector<double>> torque, std::optional<std::vector<double>> wrench,
                 uint32_t message_identifier) {
  Command c;
  c.sequence_counter = seq;
  c.reflected_sequence_counter = refl;
  c.message_identifier = message_identifier;
  if (position) { c.has_position = true; copy7(*position, c.position, "position"); }
  if (torque) { c.has_torque = true; copy7(*torque, c.torque, "torque"); }
  if (wrench) {
    if (wrench->size() != 6) throw std::invalid_argument("wrench must have 6 values");
    c.has_wrench = true;
    for (int i = 0; i < 6; ++i) c.wrench[i] = (*wrench)[i];
  }
  uint8_t buf[kMaxDatagram + 16];
  size_t n = encode_command(protocol_of(protocol), c, buf);
  return as_bytes(buf, n);
}

nb::list record_names() {
  nb::list l;
  for (const char* n : kRecordNames) l.append(n);
  for (const char* v : kVectors)
    for (int i = 0; i < kJoints; ++i) l.append(std::string(v) + "_" + std::to_string(i));
  return l;
}

nb::list snapshot_names() {
  nb::list l;
  for (const char* n : kSnapshotNames) l.append(n);
  for (const char* v : kSnapshotVectors)
    for (int i = 0; i < kJoints; ++i) l.append(std::string(v) + "_" + std::to_string(i));
  return l;
}

nb::dict counters_of(const uint64_t* c) {
  nb::dict d;
  for (int i = 0; i < cCount; ++i) d[counter_name(i)] = c[i];
  return d;
}

}  // namespace

NB_MODULE(_core, m) {
  nb::set_leak_warnings(false);  // cores kept alive by Drake systems at exit are not leaks
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const fri_core::SocketError& e) {
      PyObject* args = Py_BuildValue("(is)", e.code, e.what());
      PyErr_SetObject(PyExc_OSError, args);
      Py_XDECREF(args);
    }
  });
  m.doc() = "The compiled FRI core: wire codec, checks, reply-side safety, the UDP thread.";
  m.attr("RECORD_FIELDS") = record_names();
  m.attr("SNAPSHOT_FIELDS") = snapshot_names();
  static_assert(sizeof(kRecordNames) / sizeof(char*) + 5 * kJoints == kRecordFields, "record layout");
  static_assert(sizeof(kSnapshotNames) / sizeof(char*) + 6 * kJoints == kSnapshotFields, "snapshot layout");
  nb::list counters;
  for (int i = 0; i < cCount; ++i) counters.append(counter_name(i));
  m.attr("COUNTER_NAMES") = counters;
  m.def("decode_monitoring", &decode, nb::arg("protocol"), nb::arg("datagram"),
        "(error name, fields) of one monitoring datagram; error 'none' when it decodes.");
  m.def("encode_command", &encode, nb::arg("protocol"), nb::arg("sequence_counter"),
        nb::arg("reflected_sequence_counter"), nb::arg("position") = nb::none(), nb::arg("torque") = nb::none(),
        nb::arg("wrench") = nb::none(), nb::arg("message_identifier") = kCommandId);

  nb::class_<Session>(m, "Session", "The per-message logic without socket or thread (deterministic tests).")
      .def("__init__",
           [](Session* self, int protocol, double send_period, std::vector<double> max_torque,
              double max_torque_step, double torque_ramp_time, int min_quality, double max_command_age,
              double fade_time, int fade_out_cycles, bool position_from_measured, double position_filter_cutoff,
              double velocity_filter_cutoff, std::vector<double> lower, std::vector<double> upper,
              std::vector<double> speed, int reanchor_cycles, double late_factor) {
             new (self) Session(make_config(protocol, send_period, max_torque, max_torque_step, torque_ramp_time,
                                            min_quality, max_command_age, fade_time, fade_out_cycles,
                                            position_from_measured, position_filter_cutoff,
                                            velocity_filter_cutoff, lower, upper, speed, reanchor_cycles,
                                            late_factor));
           },
           nb::kw_only(), nb::arg("protocol"), nb::arg("send_period"), nb::arg("max_torque"),
           nb::arg("max_torque_step"), nb::arg("torque_ramp_time"), nb::arg("min_quality"),
           nb::arg("max_command_age"), nb::arg("fade_time"), nb::arg("fade_out_cycles"),
           nb::arg("position_from_measured"), nb::arg("position_filter_cutoff"),
           nb::arg("velocity_filter_cutoff"), nb::arg("lower"), nb::arg("upper"), nb::arg("speed"),
           nb::arg("reanchor_cycles"), nb::arg("late_factor"))
      .def("handle",
           [](Session& s, nb::bytes data, bool from_robot, double arrival_time, bool may_reply,
              std::optional<std::vector<double>> torque, double stamp) {
             FixedSource source;
             if (torque) {
               source.slot.valid = true;
               copy7(*torque, source.slot.torque, "torque");
               source.slot.stamp = stamp;
             }
             uint8_t reply[kMaxDatagram + 16];
             size_t n = 0;
             Record r;
             s.handle(reinterpret_cast<const uint8_t*>(data.c_str()), data.size(), from_robot, arrival_time,
                      may_reply, &source, reply, &n, &r);
             if (n) s.sent(true, 0.0);
             return nb::make_tuple(as_bytes(reply, n), as_bytes(&r, sizeof r),
                                   source.published ? nb::object(as_bytes(&source.last, sizeof source.last))
                                                    : nb::none());
           },
           nb::arg("datagram"), nb::arg("from_robot") = true, nb::arg("arrival_time") = 0.0,
           nb::arg("may_reply") = true, nb::arg("torque") = nb::none(), nb::arg("stamp") = 0.0)
      .def("request_fade_out", &Session::request_fade_out)
      .def_prop_ro("fade_out_done", &Session::fade_out_done)
      .def("counters", [](const Session& s) { return counters_of(s.counters); });

  nb::class_<Core>(m, "Core", "The UDP socket and the thread that answers the robot.")
      .def("__init__",
           [](Core* self, int protocol, double send_period, std::vector<double> max_torque,
              double max_torque_step, double torque_ramp_time, int min_quality, double max_command_age,
              double fade_time, int fade_out_cycles, bool position_from_measured, double position_filter_cutoff,
              double velocity_filter_cutoff, std::vector<double> lower, std::vector<double> upper,
              std::vector<double> speed, int reanchor_cycles, double late_factor, std::string host,
              std::string bind_host, int port, int realtime_priority, std::vector<int> cpus,
              size_t ring_capacity, double await_command) {
             SocketConfig sc;
             sc.host = host;
             sc.bind_host = bind_host;
             sc.port = port;
             sc.realtime_priority = realtime_priority;
             sc.cpus = cpus;
             sc.ring_capacity = ring_capacity;
             new (self) Core(make_config(protocol, send_period, max_torque, max_torque_step, torque_ramp_time,
                                         min_quality, max_command_age, fade_time, fade_out_cycles,
                                         position_from_measured, position_filter_cutoff, velocity_filter_cutoff,
                                         lower, upper, speed, reanchor_cycles, late_factor, await_command),
                             sc);
           },
           nb::kw_only(), nb::arg("protocol"), nb::arg("send_period"), nb::arg("max_torque"),
           nb::arg("max_torque_step"), nb::arg("torque_ramp_time"), nb::arg("min_quality"),
           nb::arg("max_command_age"), nb::arg("fade_time"), nb::arg("fade_out_cycles"),
           nb::arg("position_from_measured"), nb::arg("position_filter_cutoff"),
           nb::arg("velocity_filter_cutoff"), nb::arg("lower"), nb::arg("upper"), nb::arg("speed"),
           nb::arg("reanchor_cycles"), nb::arg("late_factor"), nb::arg("host"), nb::arg("bind_host"),
           nb::arg("port"), nb::arg("realtime_priority") = 0, nb::arg("cpus") = std::vector<int>(),
           nb::arg("ring_capacity") = size_t(1) << 16, nb::arg("await_command") = 0.0)
      .def_prop_ro("local_port", &Core::local_port)
      .def_prop_ro("running", &Core::running)
      .def("start",
           [](Core& c) {
             std::string error;
             {
               nb::gil_scoped_release release;
               error = c.start();
             }
             if (!error.empty()) throw std::runtime_error(error);
           })
      .def("stop", &Core::stop, nb::arg("timeout"), nb::call_guard<nb::gil_scoped_release>(),
           "Fade the torque out (up to timeout s), then stop the thread; True if the fade-out finished.")
      .def("close", &Core::close, nb::call_guard<nb::gil_scoped_release>())
      .def("publish_command",
           [](Core& c, std::vector<double> torque, double stamp) {
             double t[kJoints];
             copy7(torque, t, "torque");
             c.publish_command(t, stamp);
           },
           nb::arg("torque"), nb::arg("stamp"))
      .def("snapshot",
           [](const Core& c) {
             Snapshot s;
             uint32_t count = c.snapshot(&s);
             return nb::make_tuple(count, as_bytes(&s, sizeof s));
           })
      .def("wait_snapshot", &Core::wait_snapshot, nb::arg("seen"), nb::arg("timeout"),
           nb::call_guard<nb::gil_scoped_release>())
      .def("drain",
           [](Core& c) {
             std::vector<Record> out(1024);
             std::string all;
             while (true) {
               size_t n = c.drain(out.data(), out.size());
               all.append(reinterpret_cast<const char*>(out.data()), n * sizeof(Record));
               if (n < out.size()) break;
             }
             return nb::bytes(all.data(), all.size());
           })
      .def("counters", [](const Core& c) {
        uint64_t v[cCount];
        for (int i = 0; i < cCount; ++i) v[i] = c.counter(i);
        return counters_of(v);
      });

  m.def("monotonic", &monotonic_now, "CLOCK_MONOTONIC, s: the robot clock's time base (time.perf_counter's on Linux).");
  nb::list clock_counters;
  for (int i = 0; i < kClockCounters; ++i) clock_counters.append(clock_counter_name(i));
  m.attr("CLOCK_COUNTER_NAMES") = clock_counters;

  nb::class_<RobotClock>(m, "RobotClock", "fri-sim's socket and the thread that sends each tick at its deadline.")
      .def("__init__",
           [](RobotClock* self, std::string bind_host, int port, std::string client_host, int client_port,
              bool strict_client, double period, double spin, int realtime_priority, std::vector<int> cpus,
              size_t ring_capacity) {
             ClockConfig c;
             c.bind_host = bind_host;
             c.port = port;
             c.client_host = client_host;
             c.client_port = client_port;
             c.strict_client = strict_client;
             c.period = period;
             c.spin = spin;
             c.realtime_priority = realtime_priority;
             c.cpus = cpus;
             c.ring_capacity = ring_capacity;
             new (self) RobotClock(c);
           },
           nb::kw_only(), nb::arg("bind_host"), nb::arg("port"), nb::arg("client_host"), nb::arg("client_port"),
           nb::arg("strict_client") = false, nb::arg("period"), nb::arg("spin") = 0.0,
           nb::arg("realtime_priority") = 0, nb::arg("cpus") = std::vector<int>(),
           nb::arg("ring_capacity") = size_t(4096))
      .def_prop_ro("local_port", &RobotClock::local_port)
      .def_prop_ro("running", &RobotClock::running)
      .def_prop_ro("events", &RobotClock::events)
      .def_prop_ro("reply_events", &RobotClock::reply_events)
      .def_prop_ro("foreign", [](const RobotClock& c) { return c.counter(ckForeign); },
                   "Datagrams dropped as not from the client.")
      .def_prop_ro("foreign_sender",
                   [](const RobotClock& c) {
                     char host[INET_ADDRSTRLEN] = "";
                     in_addr a{c.foreign_host()};
                     inet_ntop(AF_INET, &a, host, sizeof host);
                     return nb::make_tuple(std::string(host), int(c.foreign_port()));
                   },
                   "(host, port) of the first datagram dropped as foreign (once `foreign` > 0).")
      .def("start",
           [](RobotClock& c, double t0, int64_t first) {
             std::string error;
             {
               nb::gil_scoped_release release;
               error = c.start(t0, first);
             }
             if (!error.empty()) throw std::runtime_error(error);
           },
           nb::arg("t0"), nb::arg("first") = 0, "Start the thread: tick `first` due at t0 (monotonic s).")
      .def("stop", &RobotClock::stop, nb::call_guard<nb::gil_scoped_release>())
      .def("close", &RobotClock::close, nb::call_guard<nb::gil_scoped_release>())
      .def("publish",
           [](RobotClock& c, int64_t tick, nb::bytes data) {
             return c.publish(tick, reinterpret_cast<const uint8_t*>(data.c_str()), data.size());
           },
           nb::arg("tick"), nb::arg("data"),
           "Hand the thread the bytes of tick `tick` (newer than any before); False if refused.")
      .def("send_now",
           [](RobotClock& c, nb::bytes data) {
             return c.send_now(reinterpret_cast<const uint8_t*>(data.c_str()), data.size());
           },
           nb::arg("data"), "Send now, outside the schedule (only while the thread is stopped).")
      .def("wait", &RobotClock::wait, nb::arg("seen"), nb::arg("until"), nb::arg("sends") = true,
           nb::call_guard<nb::gil_scoped_release>(),
           "Wait until the count of events (sends and replies; sends=False: reply_events, replies only) differs "
           "from `seen`, or monotonic `until`; the count.")
      .def("drain_replies",
           [](RobotClock& c) {
             static thread_local std::vector<ClockReply> out(64);
             nb::list l;
             while (true) {
               size_t n = c.drain_replies(out.data(), out.size());
               for (size_t i = 0; i < n; ++i) {
                 char host[INET_ADDRSTRLEN] = "";
                 in_addr a{out[i].host};
                 inet_ntop(AF_INET, &a, host, sizeof host);
                 l.append(nb::make_tuple(as_bytes(out[i].data, out[i].size), out[i].arrival, std::string(host),
                                         int(out[i].port)));
               }
               if (n < out.size()) break;
             }
             return l;
           },
           "The replies received since the last call: (bytes, arrival (monotonic s), host, port), oldest first.")
      .def("drain_ticks",
           [](RobotClock& c) {
             ClockTick out[256];
             nb::list l;
             while (true) {
               size_t n = c.drain_ticks(out, 256);
               for (size_t i = 0; i < n; ++i)
                 l.append(nb::make_tuple(out[i].tick, out[i].scheduled, out[i].sent, out[i].next,
                                         bool(out[i].waited), bool(out[i].ok)));
               if (n < 256) break;
             }
             return l;
           },
           "The ticks sent since the last call: (tick, scheduled, sent, next deadline, waited, ok), monotonic s.")
      .def("counters", [](const RobotClock& c) {
        nb::dict d;
        for (int i = 0; i < kClockCounters; ++i) d[clock_counter_name(i)] = c.counter(i);
        return d;
      });
}
