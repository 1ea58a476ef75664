// See core.hpp.
#include "core.hpp"

#include <arpa/inet.h>
#include <linux/futex.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace fri_core {

namespace {

double realtime_now() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

long futex(std::atomic<uint32_t>* word, int op, uint32_t value, const timespec* timeout) {
  return syscall(SYS_futex, reinterpret_cast<uint32_t*>(word), op, value, timeout, nullptr, 0);
}

}  // namespace

uint32_t parse_ipv4(const std::string& text, const char* what, const std::string& who) {
  if (text.empty()) return 0;
  in_addr addr;
  if (inet_pton(AF_INET, text.c_str(), &addr) != 1)
    throw std::runtime_error(who + what + ": not an IPv4 address: '" + text + "'");
  return addr.s_addr;
}

int bind_udp(const std::string& bind_host, int port, int extra_flags, bool reuse_address, const std::string& who,
             const std::string& cannot_bind, int* bound_port) {
  uint32_t bind_addr = bind_host.empty() ? htonl(INADDR_ANY) : parse_ipv4(bind_host, "bind_host", who);
  int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | extra_flags, 0);
  if (fd < 0) throw SocketError(errno, who + "socket(): " + std::strerror(errno));
  int one = 1;
  if (reuse_address) setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_port = htons(uint16_t(port));
  local.sin_addr.s_addr = bind_addr;
  if (bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0) {
    int e = errno;
    ::close(fd);
    throw SocketError(e, cannot_bind + " " + (bind_host.empty() ? std::string("0.0.0.0") : bind_host) + ":" +
                             std::to_string(port) + ": " + std::strerror(e));
  }
  socklen_t len = sizeof local;
  getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len);
  *bound_port = ntohs(local.sin_port);
  return fd;
}

Core::Core(const Config& config, const SocketConfig& socket)
    : config_(config), socket_(socket), session_(config), ring_(std::max<size_t>(socket.ring_capacity, 16)) {
  for (auto& t : cmd_torque_) t.store(0.0);
  for (auto& s : snap_) s.store(0.0);
  for (auto& c : counters_) c.store(0);
  host_addr_ = parse_ipv4(socket.host, "host");
  fd_ = bind_udp(socket.bind_host, socket.port, 0, false, "FRI station: ", "FRI station cannot listen on", &port_);
  timeval tv{0, 10000};  // wake every 10 ms to see a stop request
  setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
}

Core::~Core() {
  stop(0.0);
  close();
}

void Core::close() {
  if (thread_.joinable()) {
    stop_.store(true);
    thread_.join();
  }
  if (fd_ >= 0) { ::close(fd_); fd_ = -1; }
}

std::string Core::start() {
  if (thread_.joinable()) return "FRI core: already started";
  if (fd_ < 0) return "FRI core: closed";
  start_state_.store(0);
  thread_ = std::thread([this] { loop(); });
  while (start_state_.load() == 0) std::this_thread::sleep_for(std::chrono::microseconds(100));
  if (start_state_.load() == 2) {
    thread_.join();
    return start_error_;
  }
  return "";
}

bool Core::stop(double timeout) {
  if (!thread_.joinable()) return true;
  fade_.store(true);
  auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
  bool done = false;
  while (std::chrono::steady_clock::now() < until) {
    if (fade_done_flag_.load()) { done = true; break; }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  stop_.store(true);
  thread_.join();
  running_.store(false);
  return done || fade_done_flag_.load();
}

void Core::publish_command(const double* torque, double stamp) {
  uint64_t s = cmd_seq_.load(std::memory_order_relaxed);
  cmd_seq_.store(s + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  for (int i = 0; i < kJoints; ++i) cmd_torque_[i].store(torque[i], std::memory_order_relaxed);
  cmd_stamp_.store(stamp, std::memory_order_relaxed);
  cmd_seq_.store(s + 2, std::memory_order_release);
  cmd_count_.fetch_add(1, std::memory_order_release);
  if (cmd_waiters_.load()) futex(&cmd_count_, FUTEX_WAKE_PRIVATE, INT32_MAX, nullptr);
}

void Core::publish(const Snapshot& snap) {
  // the counters first, so that a reader of this snapshot sees what it brought (gaps, ...)
  for (int i = 0; i < cCount; ++i) counters_[i].store(session_.counters[i], std::memory_order_relaxed);
  uint64_t q = snap_seq_.load(std::memory_order_relaxed);
  snap_seq_.store(q + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  const double* d = reinterpret_cast<const double*>(&snap);
  for (int i = 0; i < kSnapshotFields; ++i) snap_[i].store(d[i], std::memory_order_relaxed);
  snap_count_.fetch_add(1, std::memory_order_relaxed);
  snap_seq_.store(q + 2, std::memory_order_release);
  if (snap_waiters_.load()) futex(&snap_count_, FUTEX_WAKE_PRIVATE, INT32_MAX, nullptr);
}

void Core::command(double robot_time, int state, CommandSlot* out) {
  read_command(&held_);
  if (config_.await_command > 0 && state == 4 && !(held_.valid && held_.stamp >= robot_time - 1e-9)) {
    // Lockstep: wait (bounded) for the command computed from this very message.
    auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(config_.await_command);
    cmd_waiters_.fetch_add(1);
    while (!stop_.load(std::memory_order_relaxed)) {
      if (fade_.load(std::memory_order_relaxed)) {  // the end of the run: no command will come
        session_.request_fade_out();
        break;
      }
      uint32_t seen = cmd_count_.load(std::memory_order_acquire);
      read_command(&held_);
      if (held_.valid && held_.stamp >= robot_time - 1e-9) break;
      auto left = until - std::chrono::steady_clock::now();
      if (left <= std::chrono::nanoseconds(0)) break;
      auto ns = std::min<long long>(std::chrono::duration_cast<std::chrono::nanoseconds>(left).count(),
                                    10000000);
      timespec ts{time_t(ns / 1000000000), long(ns % 1000000000)};
      futex(&cmd_count_, FUTEX_WAIT_PRIVATE, seen, &ts);
    }
    cmd_waiters_.fetch_sub(1);
  }
  *out = held_;
}

bool Core::read_command(CommandSlot* slot) const {
  for (int attempt = 0; attempt < 8; ++attempt) {
    uint64_t s1 = cmd_seq_.load(std::memory_order_acquire);
    if (s1 == 0) return false;
    if (s1 & 1) continue;
    CommandSlot c;
    for (int i = 0; i < kJoints; ++i) c.torque[i] = cmd_torque_[i].load(std::memory_order_relaxed);
    c.stamp = cmd_stamp_.load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (cmd_seq_.load(std::memory_order_relaxed) == s1) {
      c.valid = true;
      *slot = c;
      return true;
    }
  }
  return false;  // the writer is mid-write 8 times over: keep the previous command
}

uint32_t Core::snapshot(Snapshot* out) const {
  while (true) {
    uint64_t s1 = snap_seq_.load(std::memory_order_acquire);
    if (s1 & 1) continue;
    double* d = reinterpret_cast<double*>(out);
    for (int i = 0; i < kSnapshotFields; ++i) d[i] = snap_[i].load(std::memory_order_relaxed);
    uint32_t count = snap_count_.load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (snap_seq_.load(std::memory_order_relaxed) == s1) return count;
  }
}

uint32_t Core::wait_snapshot(uint32_t seen, double timeout) const {
  auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
  snap_waiters_.fetch_add(1);
  uint32_t now;
  while ((now = snap_count_.load(std::memory_order_acquire)) == seen) {
    auto left = until - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds(0)) break;
    auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
    timespec ts{time_t(ns / 1000000000), long(ns % 1000000000)};
    futex(&snap_count_, FUTEX_WAIT_PRIVATE, seen, &ts);
  }
  snap_waiters_.fetch_sub(1);
  return now;
}

size_t Core::drain(Record* out, size_t max_records) {
  uint64_t tail = ring_tail_.load(std::memory_order_relaxed);
  uint64_t head = ring_head_.load(std::memory_order_acquire);
  size_t n = size_t(std::min<uint64_t>(head - tail, max_records));
  for (size_t i = 0; i < n; ++i) out[i] = ring_[(tail + i) % ring_.size()];
  ring_tail_.store(tail + n, std::memory_order_release);
  return n;
}

std::string apply_thread_policy(const char* who, int realtime_priority, const std::vector<int>& cpus) {
  if (realtime_priority > 0) {
    sched_param p{};
    p.sched_priority = realtime_priority;
    int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p);
    if (e != 0)
      return std::string(who) + ": SCHED_FIFO priority " + std::to_string(realtime_priority) + " refused (" +
             std::strerror(e) + "; needs root or CAP_SYS_NICE)";
  }
  if (!cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int cpu : cpus) if (cpu >= 0 && cpu < CPU_SETSIZE) CPU_SET(cpu, &set);
    int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (e != 0) return std::string(who) + ": pinning to the CPUs asked refused (" + std::strerror(e) + ")";
  }
  return "";
}

void Core::loop() {
  start_error_ = apply_thread_policy("FRI core", socket_.realtime_priority, socket_.cpus);
  if (!start_error_.empty()) {
    start_state_.store(2);
    return;
  }

  struct Slot {
    uint8_t data[2048];
    size_t size = 0;
    sockaddr_in from{};
    double arrival = 0.0;
  };
  Slot slots[2];
  int cur = 0;
  uint8_t reply[kMaxDatagram + 16];
  Record record;
  char control[256];

  auto receive = [&](Slot* s, int flags) -> bool {
    iovec iov{s->data, sizeof s->data};
    msghdr msg{};
    msg.msg_name = &s->from;
    msg.msg_namelen = sizeof s->from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    ssize_t n = recvmsg(fd_, &msg, flags | MSG_TRUNC);
    if (n < 0) return false;
    s->size = size_t(n);  // MSG_TRUNC: the datagram's true size (> buffer: rejected unread)
    s->arrival = 0.0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        s->arrival = double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
      }
    }
    if (s->arrival == 0.0) s->arrival = realtime_now();
    return true;
  };

  auto process = [&](Slot* s, bool may_reply) {
    bool from_robot = host_addr_ == 0 || s->from.sin_addr.s_addr == host_addr_;
    if (fade_.load(std::memory_order_relaxed)) session_.request_fade_out();
    size_t reply_size = 0;
    size_t size = s->size > sizeof s->data ? kMaxDatagram + 1 : s->size;
    session_.handle(s->data, size, from_robot, s->arrival, may_reply, this, reply, &reply_size, &record);
    if (reply_size > 0) {
      ssize_t sent = sendto(fd_, reply, reply_size, 0, reinterpret_cast<sockaddr*>(&s->from), sizeof s->from);
      double now = realtime_now();
      record.reply_time = sent == ssize_t(reply_size) ? now : NAN;
      session_.sent(sent == ssize_t(reply_size), now - s->arrival);
    }
    if (session_.fade_out_done() && fade_.load(std::memory_order_relaxed)) fade_done_flag_.store(true);
    uint64_t head = ring_head_.load(std::memory_order_relaxed);
    if (head - ring_tail_.load(std::memory_order_acquire) < ring_.size()) {
      ring_[head % ring_.size()] = record;
      ring_head_.store(head + 1, std::memory_order_release);
    } else {
      ++session_.counters[cRingOverflow];
    }
    for (int i = 0; i < cCount; ++i) counters_[i].store(session_.counters[i], std::memory_order_relaxed);
  };

  // What the robot sent between the bind and this start (the client was still
  // doing its first-call work) is history: no cycle of this session, no loss.
  // It is read off the socket unanswered and counted (before_start).
  while (receive(&slots[cur], MSG_DONTWAIT)) ++session_.counters[cBeforeStart];
  counters_[cBeforeStart].store(session_.counters[cBeforeStart], std::memory_order_relaxed);
  running_.store(true);  // from here on every datagram is this session's
  start_state_.store(1);

  while (!stop_.load(std::memory_order_relaxed)) {
    if (fade_.load(std::memory_order_relaxed) && session_.fade_out_done()) fade_done_flag_.store(true);
    if (!receive(&slots[cur], 0)) continue;  // timeout (10 ms) or EINTR
    // Several queued (we were late): the older ones are checked, only the newest answered.
    while (receive(&slots[1 - cur], MSG_DONTWAIT)) {
      process(&slots[cur], false);
      cur = 1 - cur;
    }
    process(&slots[cur], true);
  }
  running_.store(false);
}

}  // namespace fri_core
