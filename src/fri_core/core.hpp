// The FRI core: owns the UDP socket and a thread that answers every robot
// message in the same cycle (Session does the checks and the reply), with
// the newest command the diagram published; Python reads the newest
// measurement (a seqlock snapshot) and drains a preallocated ring that holds
// every cycle.  The thread never takes the GIL, a lock or the heap.
#pragma once

#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "session.hpp"

namespace fri_core {

// A socket that cannot be opened or bound: Python sees OSError(code, what()), as from the socket module.
struct SocketError : std::runtime_error {
  SocketError(int code, const std::string& what) : std::runtime_error(what), code(code) {}
  int code;
};

// An IPv4 address in network order ("" -> 0); std::runtime_error "<who><what>: not an IPv4 address" otherwise.
uint32_t parse_ipv4(const std::string& text, const char* what, const std::string& who = "");

// A UDP socket (SOCK_CLOEXEC | extra_flags) with SO_TIMESTAMPNS (and SO_REUSEADDR if asked), bound to
// bind_host ("" = any):port (0 = a free one); *bound_port is the port it got. On failure SocketError(errno),
// worded "<who> socket(): ..." or "<cannot_bind> <host>:<port>: <strerror>".
int bind_udp(const std::string& bind_host, int port, int extra_flags, bool reuse_address, const std::string& who,
             const std::string& cannot_bind, int* bound_port);

// Give the calling thread SCHED_FIFO at `realtime_priority` (0: leave it) and pin it to `cpus`
// (empty: leave it); "" or a one-line error naming `who` (the FRI core's thread, fri-sim's clock).
std::string apply_thread_policy(const char* who, int realtime_priority, const std::vector<int>& cpus);

struct SocketConfig {
  std::string host;       // the robot's IPv4 address; empty: any sender
  std::string bind_host;  // local address
  int port = 0;           // 0: a free port
  int realtime_priority = 0;  // SCHED_FIFO priority of the thread; 0: normal scheduling
  std::vector<int> cpus;  // pin the thread to these CPUs; empty: no pinning
  size_t ring_capacity = 1 << 16;
};

class Core : private CommandSource {
 public:
  Core(const Config& config, const SocketConfig& socket);  // binds; throws std::runtime_error
  ~Core();
  int local_port() const { return port_; }
  // Start the thread; returns "" or a one-line error (SCHED_FIFO or pinning refused).
  std::string start();
  // Ask for the end-of-run fade-out, wait (up to timeout s) for it, stop the thread.
  bool stop(double timeout);
  void close();

  // Diagram side (one writer).
  void publish_command(const double* torque, double stamp);
  // Newest snapshot; returns its count (0: none yet).
  uint32_t snapshot(Snapshot* out) const;
  // Wait until the snapshot count differs from `seen` (or timeout s); returns the count.
  uint32_t wait_snapshot(uint32_t seen, double timeout) const;
  // Copy up to max_records ring records into out; returns how many.
  size_t drain(Record* out, size_t max_records);
  uint64_t counter(int i) const { return counters_[i].load(std::memory_order_relaxed); }
  bool running() const { return running_.load(); }

 private:
  void loop();
  bool read_command(CommandSlot* slot) const;
  void publish(const Snapshot& snapshot) override;
  void command(double robot_time, int state, CommandSlot* out) override;
  CommandSlot held_;

  Config config_;
  SocketConfig socket_;
  int fd_ = -1;
  int port_ = 0;
  uint32_t host_addr_ = 0;  // network order; 0 = any
  Session session_;
  std::thread thread_;
  std::atomic<bool> running_{false}, stop_{false}, fade_{false}, fade_done_flag_{false};
  std::atomic<int> start_state_{0};  // 0 pending, 1 ok, 2 failed
  std::string start_error_;

  // command seqlock (writer: Python, reader: the thread)
  std::atomic<uint64_t> cmd_seq_{0};
  std::atomic<double> cmd_torque_[kJoints];
  std::atomic<double> cmd_stamp_{0.0};
  std::atomic<uint32_t> cmd_count_{0}, cmd_waiters_{0};
  // snapshot seqlock (writer: the thread, reader: Python)
  std::atomic<uint64_t> snap_seq_{0};
  std::atomic<double> snap_[kSnapshotFields];
  mutable std::atomic<uint32_t> snap_count_{0};
  mutable std::atomic<uint32_t> snap_waiters_{0};
  // ring (SPSC)
  std::vector<Record> ring_;
  std::atomic<uint64_t> ring_head_{0}, ring_tail_{0};
  std::atomic<uint64_t> counters_[cCount];
};

}  // namespace fri_core
