// The per-message logic of the FRI client, free of sockets and threads so
// that the fuzz driver runs it directly: check one received datagram
// (sender, decode, sequence, plausibility with re-anchoring), and build the
// reply with the reply-side safety (torque clamp, per-cycle rate limit, the
// torque gate, the staleness watchdog, the fade-out at the end).
#pragma once

#include <cstddef>
#include <cstdint>

#include "wire.hpp"

namespace fri_core {

struct Config {
  Protocol protocol = Protocol::kFri1;
  double send_period = 0.001;         // s; used when a message carries no sendPeriod
  double max_torque[kJoints] = {};    // symmetric clamp, N m; 0 = none for that joint
  double max_torque_step = 2.0;       // N m per sent command, every joint
  double torque_ramp_time = 0.05;     // s, the gate from 0 to 1
  int min_quality = 1;                // below it the gate closes
  double max_command_age = 0.01;      // s of robot time; older commands fade out
  double fade_time = 0.05;            // s, the watchdog's fade to zero
  int fade_out_cycles = 50;           // replies of the end-of-run fade-out
  bool position_from_measured = false;  // jointPosition while commanding: filtered measured, not ipo
  double position_filter_cutoff = 5.0;  // Hz
  double velocity_filter_cutoff = 40.0; // Hz; <= 0 raw differences
  double lower[kJoints] = {}, upper[kJoints] = {};  // plausible joint range, rad (margin included)
  double speed[kJoints] = {};         // plausible joint speed, rad/s (factor included)
  int reanchor_cycles = 3;            // consecutive mutually plausible messages that re-anchor
  double late_factor = 2.5;           // arrival gap that counts a message late, in periods
  double await_command = 0.0;         // s the core waits for the command of an ACTIVE message (0: never)
};

// What happened to one received datagram (the ring's "disposition").
enum Disposition : int {
  kUsed = 0, kStale = 1, kReordered = 2, kImplausible = 3, kMalformed = 4, kForeign = 5,
  kRestart = 6, kReanchored = 7, kSkipped = 8,
};

enum Counter : int {
  cReceived, cForeign, cMalformed, cUsed, cStale, cReordered, cLost, cImplausible, cReanchors, cRestarts,
  cSkipped, cLate, cSent, cSendErrors, cOverruns, cStaleCycles, cStaleEvents, cBadCommand, cFadeOut,
  cRingOverflow, cBeforeStart, cMalformedBase,  // + DecodeError (per reason)
  cCount = cMalformedBase + int(DecodeError::kCount)
};
const char* counter_name(int i);

// One cycle as the ring records it (all doubles, so Python reads it as rows).
struct Record {
  double arrival_time;     // kernel receive time stamp, s (CLOCK_REALTIME)
  double reply_time;       // after sendto, s (CLOCK_REALTIME); NaN: no reply
  double sequence_counter; // robot's counter (NaN if undecodable)
  double reply_sequence_counter;
  double disposition;
  double session_state, quality;
  double robot_time;       // s, robot cycles * period since the first message
  double command_age;      // s of robot time (NaN: no command yet)
  double gate, watchdog;
  double size;
  double decode_error;
  double q[kJoints], tau[kJoints], tau_ext[kJoints], ipo[kJoints], sent[kJoints];
};
constexpr int kRecordFields = sizeof(Record) / sizeof(double);

// The newest used measurement, for the diagram.
struct Snapshot {
  double robot_time = 0.0;
  double sequence_counter = 0.0;
  double session_state = 0.0, quality = 0.0;
  double send_period_ms = 0.0, receive_multiplier = 0.0;  // 0: absent
  double arrival_time = 0.0;
  double has_ipo = 0.0;
  double gate = 0.0;
  double q[kJoints] = {}, v[kJoints] = {}, tau[kJoints] = {}, tau_ext[kJoints] = {}, ipo[kJoints] = {},
         sent[kJoints] = {};
};
constexpr int kSnapshotFields = sizeof(Snapshot) / sizeof(double);

struct CommandSlot {
  bool valid = false;
  double torque[kJoints] = {};
  double stamp = 0.0;  // robot time of the measurement it was computed from, s
};

// Where the session publishes a used measurement (before its reply is built)
// and gets the command for the reply.
struct CommandSource {
  virtual ~CommandSource() = default;
  virtual void publish(const Snapshot& snapshot) = 0;
  // The command for a reply to a message of `state` at `robot_time` (s).
  virtual void command(double robot_time, int state, CommandSlot* out) = 0;
};

// A fixed command (tests, the fuzz driver): publish keeps the last snapshot.
struct FixedSource : CommandSource {
  CommandSlot slot;
  Snapshot last;
  bool published = false;
  void publish(const Snapshot& s) override { last = s; published = true; }
  void command(double, int, CommandSlot* out) override { *out = slot; }
};

class Session {
 public:
  explicit Session(const Config& config);

  // Handle one datagram.  reply/reply_size: the datagram to send (size 0:
  // none).  A used measurement goes to source->publish before the reply is
  // built with source->command.  may_reply false: the message is superseded
  // by a newer one already queued (checked, not answered).
  void handle(const uint8_t* data, size_t size, bool from_robot, double arrival_time, bool may_reply,
              CommandSource* source, uint8_t* reply, size_t* reply_size, Record* record);
  // Count a reply as sent (or not) once the socket has spoken.
  void sent(bool ok, double took);

  void request_fade_out() { ending_ = true; }
  bool fade_out_done() const { return fade_done_ || !was_active_; }
  bool fading() const { return ending_; }
  bool active() const { return last_state_ == 4; }

  uint64_t counters[cCount] = {};

 private:
  bool plausible_step(const Monitoring& m, const double* q_ref, uint32_t seq_ref, bool ts_ref,
                      uint32_t sec_ref, uint32_t nsec_ref, int64_t d) const;
  void reply(const Monitoring& m, CommandSource* source, bool fault, uint8_t* out, size_t* size,
             Record* record);

  Config c_;
  bool have_ = false;
  uint32_t seq_ = 0;
  bool ts_ = false;
  uint32_t sec_ = 0, nsec_ = 0;
  double q_[kJoints] = {}, v_[kJoints] = {}, qf_[kJoints] = {};
  int64_t cycles_ = 0;
  double last_arrival_ = 0.0;
  // re-anchoring candidate: the last decoded, in-range but implausible message
  bool cand_ = false;
  uint32_t cand_seq_ = 0;
  bool cand_ts_ = false;
  uint32_t cand_sec_ = 0, cand_nsec_ = 0;
  double cand_q_[kJoints] = {};
  int cand_count_ = 0;
  // reply side
  double gate_ = 0.0, watchdog_ = 1.0;
  bool stale_ = false;
  double sent_[kJoints] = {};
  double last_good_[kJoints] = {};
  uint32_t client_seq_ = 0;
  bool multiplier_ref_set_ = false;
  uint32_t multiplier_ref_ = 0;
  bool was_active_ = false;
  int last_state_ = 0;
  bool ending_ = false, fade_done_ = false, fade_started_ = false;
  double fade_tau0_[kJoints] = {};
  int fade_i_ = 0, fade_cycles_ = 0;
  uint32_t pending_reply_seq_ = 0;
  // counters seen missing (counted lost), so a late arrival counts reordered instead
  static constexpr int kMissing = 64;
  uint32_t missing_[kMissing] = {};
  bool missing_set_[kMissing] = {};
  int missing_next_ = 0;
  void note_missing(uint32_t seq);
  bool take_missing(uint32_t seq);
};

}  // namespace fri_core
