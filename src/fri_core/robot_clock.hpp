// fri-sim's tick clock: the robot side's UDP socket and a thread that sends
// each monitoring message at its tick's deadline T0 + k h (CLOCK_MONOTONIC,
// clock_nanosleep TIMER_ABSTIME, an optional short spin), with the bytes
// Python prepared for that tick, and between ticks receives every reply with
// its kernel time stamp into a preallocated ring Python drains.  The thread
// never takes the GIL, a lock or the heap; it never makes up a message: a
// tick whose bytes are not there at its deadline goes out as soon as they are,
// counted late.  (fri_sim/clocked.py is its Python side.)
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

namespace fri_core {

struct ClockConfig {
  std::string bind_host;        // local address; empty: any
  int port = 0;                 // 0: a free port
  std::string client_host;      // the client's IPv4 address (datagrams from another host are dropped)
  int client_port = 0;
  bool strict_client = false;   // also drop datagrams from another port of the client's host
  double period = 0.001;        // h, s
  double spin = 0.0;            // busy-wait this long before each deadline, s
  int realtime_priority = 0;    // SCHED_FIFO priority of the thread; 0: normal scheduling
  std::vector<int> cpus;        // pin the thread to these CPUs; empty: no pinning
  size_t ring_capacity = 4096;  // replies the ring holds
};

// One reply off the socket.
struct ClockReply {
  static constexpr size_t kBytes = 4096;  // as fri_sim/link.py's reader: longer datagrams are cut
  double arrival = 0.0;                   // CLOCK_MONOTONIC s (from the kernel's receive stamp)
  uint32_t size = 0;                      // bytes kept (<= kBytes)
  uint32_t host = 0;                      // sender, network order
  uint16_t port = 0;                      // sender port, host order
  uint8_t data[kBytes];
};

// One tick sent.
struct ClockTick {
  int64_t tick = 0;          // the tick number Python published with the bytes
  double scheduled = 0.0;    // its deadline, CLOCK_MONOTONIC s
  double sent = 0.0;         // when sendto was called, CLOCK_MONOTONIC s
  double next = 0.0;         // the next tick's deadline (the schedule moves after a late tick)
  int32_t waited = 0;        // 1: late bytes: Python published them after the deadline
  int32_t ok = 0;            // 1: sendto took the whole datagram
};

enum ClockCounter {
  ckSent, ckLateBytes, ckStalls, ckThreadStalls, ckSkipped, ckReplies, ckForeign, ckReplyOverflow, ckTickOverflow, ckSendErrors,
  kClockCounters
};
const char* clock_counter_name(int i);

double monotonic_now();

class RobotClock {
 public:
  explicit RobotClock(const ClockConfig& config);  // binds; throws SocketError
  ~RobotClock();
  int local_port() const { return port_; }
  // Start the thread with tick `first` due at t0 (CLOCK_MONOTONIC s); "" or a one-line error.
  std::string start(double t0, int64_t first);
  void stop();   // end the thread (idempotent)
  void close();  // stop, close the socket

  // Python side (one writer): the bytes of tick `tick` (> every tick published before).
  bool publish(int64_t tick, const uint8_t* data, size_t size);
  // Send now, outside the schedule (the session's closing messages, after stop()).
  bool send_now(const uint8_t* data, size_t size);
  // Wait until the event count (sends and replies; with sends false: replies only, so one wake-up per
  // tick, the reply's) differs from `seen`, or CLOCK_MONOTONIC `until`; returns the count.
  uint32_t wait(uint32_t seen, double until, bool sends = true) const;
  uint32_t events() const { return events_.load(std::memory_order_acquire); }
  uint32_t reply_events() const { return reply_events_.load(std::memory_order_acquire); }
  size_t drain_replies(ClockReply* out, size_t max);
  size_t drain_ticks(ClockTick* out, size_t max);
  uint64_t counter(int i) const { return counters_[i].load(std::memory_order_acquire); }
  // The first datagram dropped as foreign: its sender (network-order host, port); valid once counted.
  uint32_t foreign_host() const { return foreign_host_.load(std::memory_order_relaxed); }
  uint16_t foreign_port() const { return foreign_port_.load(std::memory_order_relaxed); }
  bool running() const { return running_.load(); }

 private:
  void loop();
  // The published bytes of a tick >= at_least, into out_ (and when they were published).
  bool take(int64_t at_least, int64_t* tick, size_t* size, int64_t* published);
  void serve_socket();
  void signal_event(bool send);
  void bump(int i) { counters_[i].fetch_add(1, std::memory_order_relaxed); }

  ClockConfig config_;
  int fd_ = -1, wake_fd_ = -1, port_ = 0;
  uint32_t client_addr_ = 0;  // network order
  int64_t t0_ns_ = 0, first_ = 0, period_ns_ = 0, spin_ns_ = 0;
  std::thread thread_;
  std::atomic<bool> running_{false}, stop_{false};
  std::atomic<int> start_state_{0};  // 0 pending, 1 ok, 2 failed
  std::string start_error_;

  // the message slot, a seqlock (writer: Python, reader: the thread)
  static constexpr size_t kWords = 4096 / 8;
  std::atomic<uint64_t> slot_seq_{0};
  std::atomic<int64_t> slot_tick_{-1};
  std::atomic<int64_t> slot_published_{0};  // when Python published them, CLOCK_MONOTONIC ns
  std::atomic<uint64_t> slot_size_{0};
  std::atomic<uint64_t> slot_words_[kWords];
  std::atomic<bool> thread_waiting_{false};
  int64_t published_ = -1;  // Python's side only
  uint8_t out_[4096];       // the thread's copy of the bytes it sends

  // events (sends and replies), a futex word Python waits on
  mutable std::atomic<uint32_t> events_{0};
  mutable std::atomic<uint32_t> waiters_{0};
  mutable std::atomic<uint32_t> reply_events_{0};  // replies only, a futex word too
  mutable std::atomic<uint32_t> reply_waiters_{0};
  // rings (SPSC, writer: the thread)
  std::vector<ClockReply> replies_;
  std::atomic<uint64_t> reply_head_{0}, reply_tail_{0};
  std::vector<ClockTick> ticks_;
  std::atomic<uint64_t> tick_head_{0}, tick_tail_{0};
  std::atomic<uint64_t> counters_[kClockCounters];
  std::atomic<uint32_t> foreign_host_{0};
  std::atomic<uint16_t> foreign_port_{0};
};

}  // namespace fri_core
