// See session.hpp.
#include "session.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace fri_core {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

const char* const kCounterNames[] = {
    "received", "foreign", "malformed", "used", "stale", "reordered", "lost", "implausible", "reanchors",
    "restarts", "skipped", "late", "sent", "send_errors", "overruns", "stale_cycles", "stale_events",
    "bad_command", "fade_out", "ring_overflow", "before_start"};
static_assert(sizeof kCounterNames / sizeof kCounterNames[0] == cMalformedBase, "a name for every counter");

inline int32_t seq_diff(uint32_t a, uint32_t b) { return int32_t(a - b); }

inline double ts_diff(uint32_t s1, uint32_t n1, uint32_t s0, uint32_t n0) {
  return (double(s1) - double(s0)) + 1e-9 * (double(n1) - double(n0));
}

void copy_joints(double* dst, const Joints& j) {
  if (!j.present) { for (int i = 0; i < kJoints; ++i) dst[i] = kNaN; return; }
  std::memcpy(dst, j.value, sizeof(double) * kJoints);
}
}  // namespace

const char* counter_name(int i) {
  static char buf[64];
  if (i >= 0 && i < cMalformedBase) return kCounterNames[i];
  if (i >= cMalformedBase && i < cCount) {
    std::snprintf(buf, sizeof buf, "malformed_%s", decode_error_name(DecodeError(i - cMalformedBase)));
    return buf;
  }
  return "?";
}

Session::Session(const Config& config) : c_(config) {}

void Session::note_missing(uint32_t seq) {
  missing_[missing_next_] = seq;
  missing_set_[missing_next_] = true;
  missing_next_ = (missing_next_ + 1) % kMissing;
}

bool Session::take_missing(uint32_t seq) {
  for (int i = 0; i < kMissing; ++i) {
    if (missing_set_[i] && missing_[i] == seq) { missing_set_[i] = false; return true; }
  }
  return false;
}

bool Session::plausible_step(const Monitoring& m, const double* q_ref, uint32_t, bool ts_ref, uint32_t sec_ref,
                             uint32_t nsec_ref, int64_t d) const {
  double period = m.has_send_period && m.send_period_ms ? 1e-3 * m.send_period_ms : c_.send_period;
  double dt = double(d) * period;
  if (m.has_timestamp && ts_ref && (sec_ref || nsec_ref)) {
    dt = ts_diff(m.ts_sec, m.ts_nsec, sec_ref, nsec_ref);
    if (!(dt > 0.0)) return false;
    if (std::fabs(dt - double(d) * period) > 0.5 * period) return false;
  }
  for (int i = 0; i < kJoints; ++i) {
    if (std::fabs(m.measured_q.value[i] - q_ref[i]) > c_.speed[i] * dt + 1e-9) return false;
  }
  return true;
}

void Session::handle(const uint8_t* data, size_t size, bool from_robot, double arrival_time, bool may_reply,
                     CommandSource* source, uint8_t* reply_buf, size_t* reply_size, Record* rec) {
  *reply_size = 0;
  {
    double* r = reinterpret_cast<double*>(rec);
    for (int i = 0; i < kRecordFields; ++i) r[i] = kNaN;
  }
  rec->arrival_time = arrival_time;
  rec->size = double(size);
  rec->gate = gate_;
  rec->watchdog = watchdog_;
  ++counters[cReceived];
  if (!from_robot) {
    ++counters[cForeign];
    rec->disposition = kForeign;
    return;
  }
  static thread_local Monitoring m;
  DecodeError err = decode_monitoring(c_.protocol, data, size, &m);
  bool idle_fill = false;
  if (err == DecodeError::kNone && m.has_connection && m.session_state == 0 && !m.measured_q.present) {
    // IDLE (the session is over) may come without a measurement: keep the last
    // one (and its time stamp, which a new session's first message is compared with)
    idle_fill = true;
    m.measured_q.present = true;
    m.measured_q.count = kJoints;
    std::memcpy(m.measured_q.value, q_, sizeof q_);
  }
  if (err == DecodeError::kNone && (!m.has_connection || !m.measured_q.present))
    err = DecodeError::kMissingRequired;  // usable FRI, but nothing to control from
  if (err != DecodeError::kNone) {
    ++counters[cMalformed];
    ++counters[cMalformedBase + int(err)];
    rec->disposition = kMalformed;
    rec->decode_error = double(int(err));
    return;
  }
  rec->sequence_counter = m.sequence_counter;
  rec->session_state = m.session_state;
  rec->quality = m.quality;
  copy_joints(rec->q, m.measured_q);
  copy_joints(rec->tau, m.measured_tau);
  copy_joints(rec->tau_ext, m.external_tau);
  copy_joints(rec->ipo, m.ipo_q);

  Disposition disposition = kUsed;
  int64_t d = have_ ? seq_diff(m.sequence_counter, seq_) : 1;
  if (have_ && d <= 0) {
    bool monitoring = m.session_state == 1 || m.session_state == 2;
    bool later;
    if (m.has_timestamp && ts_ && (sec_ || nsec_))
      later = ts_diff(m.ts_sec, m.ts_nsec, sec_, nsec_) > 0.0;
    else
      later = d < -1000;
    if (monitoring && later) {
      ++counters[cRestarts];
      have_ = false;
      gate_ = 0.0;
      multiplier_ref_set_ = false;
      disposition = kRestart;
      d = 1;
    } else if (d < 0 && take_missing(m.sequence_counter)) {
      // counted lost when the newer one came: reordered instead
      if (counters[cLost] > 0) --counters[cLost];
      ++counters[cReordered];
      rec->disposition = kReordered;
      return;
    } else if (d < 0 && m.has_timestamp && ts_ && (sec_ || nsec_) &&
               ts_diff(m.ts_sec, m.ts_nsec, sec_, nsec_) > 0.0) {
      // an older counter with a later time stamp, outside a new session
      ++counters[cImplausible];
      rec->disposition = kImplausible;
      return;
    } else {
      ++counters[cStale];
      rec->disposition = kStale;
      return;
    }
  }

  const double* q = m.measured_q.value;
  bool in_range = true;
  for (int i = 0; i < kJoints; ++i)
    if (c_.lower[i] < c_.upper[i] && (q[i] < c_.lower[i] || q[i] > c_.upper[i])) in_range = false;
  bool ok = idle_fill || (in_range && (!have_ || plausible_step(m, q_, seq_, ts_, sec_, nsec_, d)));
  if (!ok) {
    bool reanchor = false;
    if (in_range) {
      int64_t dc = cand_ ? seq_diff(m.sequence_counter, cand_seq_) : 0;
      if (cand_ && dc >= 1 && plausible_step(m, cand_q_, cand_seq_, cand_ts_, cand_sec_, cand_nsec_, dc))
        ++cand_count_;
      else
        cand_count_ = 1;
      cand_ = true;
      cand_seq_ = m.sequence_counter;
      cand_ts_ = m.has_timestamp;
      cand_sec_ = m.ts_sec;
      cand_nsec_ = m.ts_nsec;
      std::memcpy(cand_q_, q, sizeof cand_q_);
      reanchor = cand_count_ >= std::max(1, c_.reanchor_cycles);
    } else {
      cand_ = false;
      cand_count_ = 0;
    }
    if (!reanchor) {
      ++counters[cImplausible];
      rec->disposition = kImplausible;
      // Not answered: no command goes out on a measurement not trusted (if
      // they stay implausible the robot stops on its own; re-anchoring ends a
      // run of them that agree with each other).
      return;
    }
    ++counters[cReanchors];
    disposition = kReanchored;
    if (have_ && d > 1) counters[cLost] += uint64_t(d - 1);
    have_ = false;  // a fresh first sample: velocity 0
    d = 1;
  }
  cand_ = false;
  cand_count_ = 0;

  double period = m.has_send_period && m.send_period_ms ? 1e-3 * m.send_period_ms : c_.send_period;
  if (have_ && idle_fill) {
    if (d > 1) counters[cLost] += uint64_t(d - 1);
    cycles_ += d;
  } else if (have_) {
    if (d > 1) {
      counters[cLost] += uint64_t(d - 1);
      for (int64_t g = 1; g < d && g <= kMissing; ++g) note_missing(seq_ + uint32_t(g));
    }
    double dt = double(d) * period;
    if (m.has_timestamp && ts_ && (sec_ || nsec_)) dt = ts_diff(m.ts_sec, m.ts_nsec, sec_, nsec_);
    double a = c_.velocity_filter_cutoff > 0 ? 1.0 - std::exp(-2.0 * M_PI * c_.velocity_filter_cutoff * dt) : 1.0;
    double b = 1.0 - std::exp(-2.0 * M_PI * c_.position_filter_cutoff * dt);
    for (int i = 0; i < kJoints; ++i) {
      double raw = (q[i] - q_[i]) / dt;
      v_[i] += a * (raw - v_[i]);
      qf_[i] += b * (q[i] - qf_[i]);
    }
    cycles_ += d;
    if (arrival_time - last_arrival_ > c_.late_factor * period) ++counters[cLate];
  } else {
    for (int i = 0; i < kJoints; ++i) { v_[i] = 0.0; qf_[i] = q[i]; }
    if (counters[cUsed] > 0) cycles_ += 1;
  }
  have_ = true;
  seq_ = m.sequence_counter;
  if (!idle_fill) {
    ts_ = m.has_timestamp;
    sec_ = m.ts_sec;
    nsec_ = m.ts_nsec;
  }
  std::memcpy(q_, q, sizeof q_);
  last_arrival_ = arrival_time;
  ++counters[cUsed];
  rec->disposition = disposition;
  rec->robot_time = double(cycles_) * c_.send_period;

  Snapshot snapshot;
  Snapshot* snap = &snapshot;
  snap->robot_time = double(cycles_) * c_.send_period;
  snap->sequence_counter = m.sequence_counter;
  snap->session_state = m.session_state;
  snap->quality = m.quality;
  snap->send_period_ms = m.has_send_period ? m.send_period_ms : 0;
  snap->receive_multiplier = m.has_receive_multiplier ? m.receive_multiplier : 0;
  snap->arrival_time = arrival_time;
  snap->has_ipo = m.ipo_q.present ? 1.0 : 0.0;
  snap->gate = gate_;
  std::memcpy(snap->q, q, sizeof snap->q);
  std::memcpy(snap->v, v_, sizeof snap->v);
  copy_joints(snap->tau, m.measured_tau);
  copy_joints(snap->tau_ext, m.external_tau);
  copy_joints(snap->ipo, m.ipo_q);
  std::memcpy(snap->sent, sent_, sizeof snap->sent);
  source->publish(snapshot);

  if (may_reply) {
    reply(m, source, false, reply_buf, reply_size, rec);
  } else {
    ++counters[cSkipped];
    rec->disposition = kSkipped;
  }
}

void Session::reply(const Monitoring& m, CommandSource* source, bool fault, uint8_t* out, size_t* size,
                    Record* rec) {
  int state = m.session_state;
  last_state_ = state;
  double h = c_.send_period;
  double robot_time = double(cycles_) * c_.send_period;
  CommandSlot command;
  source->command(robot_time, ending_ ? -1 : state, &command);

  double cmd[kJoints] = {};
  if (command.valid) {
    bool bad = false;
    for (int i = 0; i < kJoints; ++i) {
      if (std::isfinite(command.torque[i])) {
        cmd[i] = command.torque[i];
      } else {
        bad = true;
        cmd[i] = last_good_[i];
      }
    }
    if (bad) { ++counters[cBadCommand]; fault = true; }
    std::memcpy(last_good_, cmd, sizeof cmd);
    rec->command_age = robot_time - command.stamp;
  }
  for (int i = 0; i < kJoints; ++i)
    if (c_.max_torque[i] > 0) cmd[i] = std::clamp(cmd[i], -c_.max_torque[i], c_.max_torque[i]);

  if (state != 4) {
    gate_ = 0.0;
    watchdog_ = 1.0;
    stale_ = false;
  } else {
    was_active_ = true;
    bool healthy = m.quality >= c_.min_quality && !fault;
    double step = c_.torque_ramp_time > 0 ? h / c_.torque_ramp_time : 1.0;
    gate_ = healthy ? std::min(1.0, gate_ + step) : std::max(0.0, gate_ - step);
    if (command.valid && !(rec->command_age <= c_.max_command_age + 1e-9)) {
      if (!stale_) ++counters[cStaleEvents];
      stale_ = true;
      ++counters[cStaleCycles];
      watchdog_ = c_.fade_time > 0 ? std::max(0.0, watchdog_ - h / c_.fade_time) : 0.0;
    } else {
      stale_ = false;
      watchdog_ = std::min(1.0, watchdog_ + step);
    }
  }
  rec->gate = gate_;
  rec->watchdog = watchdog_;
  if (state == 0) return;  // IDLE: nothing to answer
  if (fade_done_) return;  // after the end-of-run fade-out the client is gone

  uint32_t multiplier = m.has_receive_multiplier ? m.receive_multiplier : 0;
  if (multiplier > 1) {
    if (!multiplier_ref_set_) { multiplier_ref_ = m.sequence_counter - 1; multiplier_ref_set_ = true; }
    if (seq_diff(m.sequence_counter, multiplier_ref_) < int64_t(multiplier)) return;
    multiplier_ref_ = m.sequence_counter;
  }

  Command command_out;
  command_out.sequence_counter = client_seq_;
  command_out.reflected_sequence_counter = m.sequence_counter;
  bool commanding = state == 3 || state == 4;
  if (commanding) {
    command_out.has_position = true;
    const double* p = c_.position_from_measured ? qf_ : (m.ipo_q.present ? m.ipo_q.value : m.measured_q.value);
    std::memcpy(command_out.position, p, sizeof command_out.position);
  } else if (c_.protocol == Protocol::kFri1) {
    command_out.has_position = true;
    const double* p = m.commanded_q.present ? m.commanded_q.value : m.measured_q.value;
    std::memcpy(command_out.position, p, sizeof command_out.position);
  }
  double torque[kJoints] = {};
  if (state == 3) {
    // COMMANDING_WAIT: zero torque, reached within the rate limit too (a
    // message that says WAIT right after ACTIVE must not cut the torque).
    double s = c_.max_torque_step;
    for (int i = 0; i < kJoints; ++i) torque[i] = std::clamp(0.0, sent_[i] - s, sent_[i] + s);
  } else if (state == 4) {
    if (ending_) {
      if (!fade_started_) {
        fade_started_ = true;
        std::memcpy(fade_tau0_, sent_, sizeof fade_tau0_);
        double peak = 0.0;
        for (double t : sent_) peak = std::max(peak, std::fabs(t));
        fade_cycles_ = std::max(c_.fade_out_cycles, int(std::ceil(peak / c_.max_torque_step - 1e-12)));
        fade_cycles_ = std::max(fade_cycles_, 1);
      }
      ++fade_i_;
      double f = fade_i_ >= fade_cycles_ ? 0.0 : 1.0 - double(fade_i_) / fade_cycles_;
      // Rate-limited as well: after a reply without torque the fade goes on from zero.
      double s = c_.max_torque_step;
      for (int i = 0; i < kJoints; ++i) torque[i] = std::clamp(fade_tau0_[i] * f, sent_[i] - s, sent_[i] + s);
      ++counters[cFadeOut];
      if (fade_i_ >= fade_cycles_) fade_done_ = true;
    } else {
      double s = c_.max_torque_step;
      for (int i = 0; i < kJoints; ++i)
        torque[i] = std::clamp(gate_ * watchdog_ * cmd[i], sent_[i] - s, sent_[i] + s);
    }
  }
  if (commanding) {
    command_out.has_torque = true;
    std::memcpy(command_out.torque, torque, sizeof torque);
  }
  std::memcpy(sent_, torque, sizeof sent_);  // zero outside COMMANDING_ACTIVE
  std::memcpy(rec->sent, torque, sizeof rec->sent);
  *size = encode_command(c_.protocol, command_out, out);
  rec->reply_sequence_counter = client_seq_;
  pending_reply_seq_ = client_seq_;
}

void Session::sent(bool ok, double took) {
  if (!ok) { ++counters[cSendErrors]; return; }
  ++counters[cSent];
  client_seq_ = pending_reply_seq_ + 1;
  if (took > c_.send_period) ++counters[cOverruns];
}

}  // namespace fri_core
