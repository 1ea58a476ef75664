// See robot_clock.hpp.
#include "robot_clock.hpp"

#include <arpa/inet.h>
#include <linux/futex.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>

#include "core.hpp"  // SocketError

namespace fri_core {

namespace {

const char* const kCounterNames[kClockCounters] = {
    "sent", "late_bytes", "stalls", "thread_stalls", "skipped", "replies", "foreign", "reply_overflow", "tick_overflow",
    "send_errors"};

int64_t now_ns(clockid_t clock) {
  timespec ts;
  clock_gettime(clock, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

timespec to_timespec(int64_t ns) { return timespec{time_t(ns / 1000000000), long(ns % 1000000000)}; }

long futex(std::atomic<uint32_t>* word, int op, uint32_t value, const timespec* timeout) {
  return syscall(SYS_futex, reinterpret_cast<uint32_t*>(word), op, value, timeout, nullptr, 0);
}

}  // namespace

const char* clock_counter_name(int i) { return (i >= 0 && i < kClockCounters) ? kCounterNames[i] : "?"; }

double monotonic_now() { return 1e-9 * double(now_ns(CLOCK_MONOTONIC)); }

RobotClock::RobotClock(const ClockConfig& config)
    : config_(config), replies_(std::max<size_t>(config.ring_capacity, 16)), ticks_(1 << 14) {
  for (auto& w : slot_words_) w.store(0);
  for (auto& c : counters_) c.store(0);
  if (!(config.period > 0)) throw std::invalid_argument("fri-sim clock: period must be > 0 s");
  if (!(config.spin >= 0 && config.spin < config.period))
    throw std::invalid_argument("fri-sim clock: spin must be >= 0 s and shorter than the period");
  period_ns_ = std::llround(config.period * 1e9);
  spin_ns_ = std::llround(config.spin * 1e9);
  if (config.client_host.empty()) throw std::runtime_error("fri-sim clock: client_host: not an IPv4 address: ''");
  client_addr_ = parse_ipv4(config.client_host, "client_host", "fri-sim clock: ");
  fd_ = bind_udp(config.bind_host, config.port, SOCK_NONBLOCK, true, "fri-sim clock: ", "fri-sim cannot bind", &port_);
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw SocketError(e, std::string("fri-sim clock: eventfd(): ") + std::strerror(e));
  }
}

RobotClock::~RobotClock() { close(); }

void RobotClock::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true);
  uint64_t one = 1;
  if (write(wake_fd_, &one, sizeof one) < 0) {}  // wakes a thread waiting for late bytes
  thread_.join();
  running_.store(false);
}

void RobotClock::close() {
  stop();
  if (fd_ >= 0) { ::close(fd_); fd_ = -1; }
  if (wake_fd_ >= 0) { ::close(wake_fd_); wake_fd_ = -1; }
}

std::string RobotClock::start(double t0, int64_t first) {
  if (thread_.joinable()) return "fri-sim clock: already started";
  if (fd_ < 0) return "fri-sim clock: closed";
  t0_ns_ = std::llround(t0 * 1e9);
  first_ = first;
  stop_.store(false);
  start_state_.store(0);
  thread_ = std::thread([this] { loop(); });
  while (start_state_.load() == 0) std::this_thread::sleep_for(std::chrono::microseconds(100));
  if (start_state_.load() == 2) {
    thread_.join();
    return start_error_;
  }
  return "";
}

bool RobotClock::publish(int64_t tick, const uint8_t* data, size_t size) {
  if (tick <= published_ || size > sizeof out_) return false;
  uint64_t s = slot_seq_.load(std::memory_order_relaxed);
  slot_seq_.store(s + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  for (size_t i = 0; i * 8 < size; ++i) {
    uint64_t w = 0;
    std::memcpy(&w, data + 8 * i, std::min<size_t>(8, size - 8 * i));
    slot_words_[i].store(w, std::memory_order_relaxed);
  }
  slot_size_.store(size, std::memory_order_relaxed);
  slot_tick_.store(tick, std::memory_order_relaxed);
  slot_published_.store(now_ns(CLOCK_MONOTONIC), std::memory_order_relaxed);
  slot_seq_.store(s + 2, std::memory_order_seq_cst);
  published_ = tick;
  if (thread_waiting_.load(std::memory_order_seq_cst)) {  // the thread waits for these bytes: wake it
    uint64_t one = 1;
    if (write(wake_fd_, &one, sizeof one) < 0) {}
  }
  return true;
}

bool RobotClock::take(int64_t at_least, int64_t* tick, size_t* size, int64_t* published) {
  for (int attempt = 0; attempt < 64; ++attempt) {
    uint64_t s1 = slot_seq_.load(std::memory_order_seq_cst);
    if (s1 & 1) continue;
    int64_t t = slot_tick_.load(std::memory_order_relaxed);
    size_t n = size_t(slot_size_.load(std::memory_order_relaxed));
    int64_t when = slot_published_.load(std::memory_order_relaxed);
    if (t < at_least || n > sizeof out_) {
      std::atomic_thread_fence(std::memory_order_acquire);
      if (slot_seq_.load(std::memory_order_relaxed) == s1) return false;
      continue;
    }
    for (size_t i = 0; i * 8 < n; ++i) {
      uint64_t w = slot_words_[i].load(std::memory_order_relaxed);
      std::memcpy(out_ + 8 * i, &w, std::min<size_t>(8, n - 8 * i));
    }
    std::atomic_thread_fence(std::memory_order_acquire);
    if (slot_seq_.load(std::memory_order_relaxed) == s1) {
      *tick = t;
      *size = n;
      *published = when;
      return true;
    }
  }
  return false;  // the writer is mid-write 64 times over: look again later
}

bool RobotClock::send_now(const uint8_t* data, size_t size) {
  if (fd_ < 0 || thread_.joinable()) return false;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(uint16_t(config_.client_port));
  to.sin_addr.s_addr = client_addr_;
  return sendto(fd_, data, size, 0, reinterpret_cast<sockaddr*>(&to), sizeof to) == ssize_t(size);
}

void RobotClock::signal_event(bool send) {
  events_.fetch_add(1, std::memory_order_seq_cst);
  if (!send) reply_events_.fetch_add(1, std::memory_order_seq_cst);
  if (waiters_.load(std::memory_order_seq_cst)) futex(&events_, FUTEX_WAKE_PRIVATE, INT32_MAX, nullptr);
  if (!send && reply_waiters_.load(std::memory_order_seq_cst))
    futex(&reply_events_, FUTEX_WAKE_PRIVATE, INT32_MAX, nullptr);
}

uint32_t RobotClock::wait(uint32_t seen, double until, bool sends) const {
  int64_t until_ns = std::llround(until * 1e9);
  std::atomic<uint32_t>& word = sends ? events_ : reply_events_;
  std::atomic<uint32_t>& waiters = sends ? waiters_ : reply_waiters_;
  waiters.fetch_add(1, std::memory_order_seq_cst);
  uint32_t now;
  while ((now = word.load(std::memory_order_seq_cst)) == seen) {
    int64_t left = until_ns - now_ns(CLOCK_MONOTONIC);
    if (left <= 0) break;
    timespec ts = to_timespec(left);
    futex(&word, FUTEX_WAIT_PRIVATE, seen, &ts);
  }
  waiters.fetch_sub(1);
  return now;
}

size_t RobotClock::drain_replies(ClockReply* out, size_t max) {
  uint64_t tail = reply_tail_.load(std::memory_order_relaxed);
  uint64_t head = reply_head_.load(std::memory_order_acquire);
  size_t n = size_t(std::min<uint64_t>(head - tail, max));
  for (size_t i = 0; i < n; ++i) {
    const ClockReply& r = replies_[(tail + i) % replies_.size()];
    out[i].arrival = r.arrival;
    out[i].size = r.size;
    out[i].host = r.host;
    out[i].port = r.port;
    std::memcpy(out[i].data, r.data, r.size);
  }
  reply_tail_.store(tail + n, std::memory_order_release);
  return n;
}

size_t RobotClock::drain_ticks(ClockTick* out, size_t max) {
  uint64_t tail = tick_tail_.load(std::memory_order_relaxed);
  uint64_t head = tick_head_.load(std::memory_order_acquire);
  size_t n = size_t(std::min<uint64_t>(head - tail, max));
  for (size_t i = 0; i < n; ++i) out[i] = ticks_[(tail + i) % ticks_.size()];
  tick_tail_.store(tail + n, std::memory_order_release);
  return n;
}

void RobotClock::serve_socket() {
  // Every datagram queued, with its kernel receive stamp (CLOCK_REALTIME) moved onto CLOCK_MONOTONIC,
  // as stations/fri/udp.py does: the arrival is when it reached the socket, not when this thread looked.
  char control[256];
  bool any = false;
  while (true) {
    uint64_t head = reply_head_.load(std::memory_order_relaxed);
    bool room = head - reply_tail_.load(std::memory_order_acquire) < replies_.size();
    static thread_local ClockReply spill;  // read into when the ring is full (the datagram is dropped)
    ClockReply* r = room ? &replies_[head % replies_.size()] : &spill;
    sockaddr_in from{};
    iovec iov{r->data, sizeof r->data};
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      continue;  // e.g. ICMP port unreachable surfaced on Linux, EINTR
    }
    // CLOCK_REALTIME read first: were the thread held up between the two reads, the arrival
    // comes out later than it was, never earlier, and never later than the read.
    int64_t real = now_ns(CLOCK_REALTIME);
    int64_t mono = now_ns(CLOCK_MONOTONIC);
    int64_t queued = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        queued = real - (int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec);
        queued = std::min<int64_t>(std::max<int64_t>(queued, 0), 1000000000);
      }
    }
    if (from.sin_addr.s_addr != client_addr_ ||
        (config_.strict_client && ntohs(from.sin_port) != uint16_t(config_.client_port))) {
      if (counters_[ckForeign].load(std::memory_order_relaxed) == 0) {
        foreign_host_.store(from.sin_addr.s_addr, std::memory_order_relaxed);
        foreign_port_.store(ntohs(from.sin_port), std::memory_order_relaxed);
      }
      counters_[ckForeign].fetch_add(1, std::memory_order_release);
      continue;
    }
    bump(ckReplies);
    if (!room) { bump(ckReplyOverflow); continue; }
    r->arrival = 1e-9 * double(mono - queued);
    r->size = uint32_t(std::min<ssize_t>(n, ssize_t(sizeof r->data)));
    r->host = from.sin_addr.s_addr;
    r->port = ntohs(from.sin_port);
    reply_head_.store(head + 1, std::memory_order_release);
    any = true;
  }
  if (any) signal_event(false);
}

void RobotClock::loop() {
  start_error_ = apply_thread_policy("fri-sim clock", config_.realtime_priority, config_.cpus);
  if (!start_error_.empty()) {
    start_state_.store(2);
    return;
  }
  prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);  // timer wake-ups to the ns, not the default 50 us late
  running_.store(true);
  start_state_.store(1);

  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(uint16_t(config_.client_port));
  to.sin_addr.s_addr = client_addr_;
  // Replies are served until shortly before the deadline; the last stretch is one absolute sleep
  // (and the spin), so a reply landing then waits in the socket (its stamp kept) until the tick is out.
  const int64_t approach = std::min<int64_t>(50000, period_ns_ / 4);
  int64_t k = first_;
  int64_t deadline = t0_ns_;
  pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};

  while (!stop_.load(std::memory_order_relaxed)) {
    // 1. Between ticks: receive every reply, until shortly before the deadline.
    while (!stop_.load(std::memory_order_relaxed)) {
      int64_t left = deadline - spin_ns_ - approach - now_ns(CLOCK_MONOTONIC);
      if (left <= 0) break;
      timespec ts = to_timespec(std::min<int64_t>(left, 10000000));  // see a stop request every 10 ms
      if (ppoll(fds, 1, &ts, nullptr) > 0 && (fds[0].revents & (POLLIN | POLLERR))) serve_socket();
    }
    if (stop_.load(std::memory_order_relaxed)) break;
    // 2. The absolute sleep to the deadline less the spin, then the spin.
    timespec wake = to_timespec(deadline - spin_ns_);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {}
    while (now_ns(CLOCK_MONOTONIC) < deadline) {}
    // 3. The bytes of tick k (or of a later one, when Python skipped ticks after a long stall).
    int64_t tick = 0;
    size_t size = 0;
    int64_t published = 0;
    if (!take(k, &tick, &size, &published)) {
      thread_waiting_.store(true, std::memory_order_seq_cst);
      while (!take(k, &tick, &size, &published)) {
        if (stop_.load(std::memory_order_relaxed)) break;
        timespec ts = to_timespec(10000000);
        if (ppoll(fds, 2, &ts, nullptr) > 0) {
          if (fds[0].revents & (POLLIN | POLLERR)) serve_socket();
          if (fds[1].revents & POLLIN) {
            uint64_t value;
            if (read(wake_fd_, &value, sizeof value) < 0) {}
          }
        }
      }
      thread_waiting_.store(false, std::memory_order_relaxed);
      if (stop_.load(std::memory_order_relaxed)) break;
    }
    int64_t sent = now_ns(CLOCK_MONOTONIC);  // stamped before sendto: on loopback it returns after the wake-up
    bool ok = sendto(fd_, out_, size, 0, reinterpret_cast<sockaddr*>(&to), sizeof to) == ssize_t(size);
    int64_t lag = sent - deadline;
    // Late bytes: Python's fault, not the thread's (which may itself have woken late).
    bool waited = published > deadline;
    // The robot keeps its own clock: a tick sent more than half a period late moves the schedule
    // with it (the next one period later, no burst), as fri_sim/robot.py's loop does.
    int64_t next = lag > period_ns_ / 2 ? sent + period_ns_ : deadline + period_ns_;
    bump(ckSent);
    if (!ok) bump(ckSendErrors);
    if (waited) bump(ckLateBytes);
    if (lag > period_ns_) bump(ckStalls);
    if (lag > period_ns_ && !waited) bump(ckThreadStalls);  // the bytes were there: the thread itself was late
    if (tick > k) counters_[ckSkipped].fetch_add(uint64_t(tick - k), std::memory_order_relaxed);
    uint64_t head = tick_head_.load(std::memory_order_relaxed);
    if (head - tick_tail_.load(std::memory_order_acquire) < ticks_.size()) {
      ClockTick& t = ticks_[head % ticks_.size()];
      t.tick = tick;
      t.scheduled = 1e-9 * double(deadline);
      t.sent = 1e-9 * double(sent);
      t.next = 1e-9 * double(next);
      t.waited = waited;
      t.ok = ok;
      tick_head_.store(head + 1, std::memory_order_release);
    } else {
      bump(ckTickOverflow);
    }
    signal_event(true);
    k = tick + 1;
    deadline = next;
    serve_socket();  // what came during the last stretch
  }
  running_.store(false);
}

}  // namespace fri_core
