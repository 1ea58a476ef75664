// Standalone fuzz driver of the FRI core (no Python): mutated datagrams
// through the decoder and the check + reply path of Session, built with
// AddressSanitizer and UBSan (CMake option FRI_CORE_FUZZ, or
// scripts/fuzz_fri_core.sh).
//
// Seeds are recorded fri-sim sessions of every FRI version
// (tests/data/fri_corpus/<protocol>.bin, [u32 LE length][datagram] records,
// written by scripts/record_fri_corpus.py).  Each round replays a session in
// order, mutating each datagram with probability 1/2 (bit flips, set bytes,
// truncation, insertions, deletions, splices with other datagrams, special
// doubles; for FRI 2.7 mostly inside the frame, re-framed with a valid CRC so
// the payload is what gets tested), with random commands (huge, NaN, stale),
// foreign senders and skipped replies mixed in, and ends with a fade-out.
// Checked after every datagram:
// - every datagram is counted once: received = foreign + malformed + stale +
//   reordered + implausible + used, and the malformed reasons add up;
// - the record's disposition is the counter that moved;
// - a reply is at most 1500 bytes, its 2.7 frame (length, CRC-32) is valid,
//   and the jointTorque read back from its bytes is finite, within max_torque,
//   and within max_torque_step of the torque the robot applied before (the
//   previous reply's, zero after a reply without torque).
// Exit status 0 only if every check held.
//
//   fri_core_fuzz [--iterations N] [--seed S] corpus/fri1.bin corpus/fri2.5.bin corpus/fri2.7.bin
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "session.hpp"

using namespace fri_core;

namespace {

using Bytes = std::vector<uint8_t>;

std::vector<Bytes> load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  Bytes all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<Bytes> out;
  size_t i = 0;
  while (i + 4 <= all.size()) {
    uint32_t n = uint32_t(all[i]) | uint32_t(all[i + 1]) << 8 | uint32_t(all[i + 2]) << 16 |
                 uint32_t(all[i + 3]) << 24;
    if (i + 4 + n > all.size()) break;
    out.emplace_back(all.begin() + i + 4, all.begin() + i + 4 + n);
    i += 4 + n;
  }
  return out;
}

Bytes frame(const Bytes& payload) {
  Bytes out(4);
  uint32_t n = uint32_t(payload.size());
  for (int i = 0; i < 4; ++i) out[i] = uint8_t(n >> (8 * i));
  out.insert(out.end(), payload.begin(), payload.end());
  uint32_t crc = crc32(payload.data(), payload.size());
  for (int i = 0; i < 4; ++i) out.push_back(uint8_t(crc >> (8 * i)));
  return out;
}

Bytes unframe(const Bytes& d) { return d.size() >= 8 ? Bytes(d.begin() + 4, d.end() - 4) : d; }

struct Mutator {
  std::mt19937_64 rng;
  size_t below(size_t n) { return n ? size_t(rng() % n) : 0; }
  void mutate(Bytes& b, const std::vector<Bytes>& pool) {
    static const int counts[] = {1, 1, 2, 3, 8};
    int rounds = counts[below(5)];
    for (int r = 0; r < rounds; ++r) {
      switch (below(7)) {
        case 0: if (!b.empty()) b[below(b.size())] ^= uint8_t(1u << below(8)); break;
        case 1: {
          static const uint8_t special[] = {0, 0x7f, 0x80, 0xff};
          if (!b.empty()) b[below(b.size())] = below(2) ? special[below(4)] : uint8_t(rng());
          break;
        }
        case 2: if (!b.empty()) b.resize(below(b.size())); break;
        case 3: {
          size_t at = below(b.size() + 1), n = 1 + below(4);
          Bytes ins(n);
          for (auto& x : ins) x = uint8_t(rng());
          b.insert(b.begin() + at, ins.begin(), ins.end());
          break;
        }
        case 4: if (!b.empty()) {
          size_t at = below(b.size()), n = std::min(b.size() - at, 1 + below(8));
          b.erase(b.begin() + at, b.begin() + at + n);
        } break;
        case 5: {
          const Bytes& other = pool[below(pool.size())];
          size_t i = below(b.size() + 1), j = below(other.size() + 1);
          b.resize(i);
          b.insert(b.end(), other.begin() + j, other.end());
          break;
        }
        case 6: if (b.size() >= 8) {
          static const double special[] = {std::numeric_limits<double>::quiet_NaN(), INFINITY, -INFINITY, 1e308,
                                           5e-324};
          double d = special[below(5)];
          std::memcpy(&b[below(b.size() - 7)], &d, 8);
        } break;
      }
    }
  }
};

int failures = 0;
void fail(const char* what, uint64_t iteration) {
  if (++failures <= 20) std::fprintf(stderr, "fuzz: check failed at datagram %llu: %s\n",
                                     (unsigned long long)iteration, what);
}

// jointTorque read back from a reply's bytes (the last field of commandData).
bool reply_torque(Protocol p, const uint8_t* r, size_t n, double* torque, bool* has) {
  const uint8_t* payload = r;
  size_t len = n;
  if (p == Protocol::kFri27) {
    if (n < 8) return false;
    uint32_t l = uint32_t(r[0]) | uint32_t(r[1]) << 8 | uint32_t(r[2]) << 16 | uint32_t(r[3]) << 24;
    if (l != n - 8) return false;
    uint32_t c = uint32_t(r[n - 4]) | uint32_t(r[n - 3]) << 8 | uint32_t(r[n - 2]) << 16 | uint32_t(r[n - 1]) << 24;
    if (c != crc32(r + 4, l)) return false;
    payload = r + 4;
    len = l;
  }
  *has = false;
  if (len < 65 + 10) return true;
  const uint8_t* jt = payload + len - 65;
  if (jt[0] != 0x1a || jt[1] != 63) return true;
  for (int i = 0; i < kJoints; ++i) {
    if (jt[2 + 9 * i] != 0x09) return false;
    std::memcpy(&torque[i], jt + 3 + 9 * i, 8);
  }
  *has = true;
  return true;
}

Config config_for(Protocol p) {
  Config c;
  c.protocol = p;
  const double deg = M_PI / 180.0;
  const double limit[] = {170, 120, 170, 120, 170, 120, 175};   // iiwa 7 joint range, deg
  const double speed[] = {98, 98, 100, 130, 140, 180, 180};     // iiwa 7 joint speed, deg/s
  const double effort[] = {176, 176, 110, 110, 110, 40, 40};    // iiwa 7 effort limits, N m
  for (int i = 0; i < kJoints; ++i) {
    c.lower[i] = -limit[i] * deg - 0.05;
    c.upper[i] = limit[i] * deg + 0.05;
    c.speed[i] = 1.5 * speed[i] * deg;
    c.max_torque[i] = effort[i];
  }
  c.fade_out_cycles = 20;
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  uint64_t iterations = 1000000, seed = 1;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--iterations" && i + 1 < argc) iterations = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else files.push_back(a);
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: fri_core_fuzz [--iterations N] [--seed S] CORPUS.bin...\n");
    return 2;
  }
  struct Version { Protocol p; std::vector<Bytes> seeds; std::string name; };
  std::vector<Version> versions;
  for (auto& f : files) {
    Protocol p = f.find("2.7") != std::string::npos ? Protocol::kFri27
                 : f.find("2.5") != std::string::npos ? Protocol::kFri25 : Protocol::kFri1;
    auto seeds = load(f);
    if (seeds.empty()) { std::fprintf(stderr, "fuzz: no datagrams in %s\n", f.c_str()); return 2; }
    versions.push_back({p, seeds, f});
  }
  Mutator mut{std::mt19937_64(seed)};
  auto t0 = std::chrono::steady_clock::now();
  uint64_t done = 0, replies = 0, torque_replies = 0, accepted = 0;
  uint64_t totals[cCount] = {};
  double max_step_seen = 0.0;
  static uint8_t reply[kMaxDatagram + 16];
  while (done < iterations) {
    for (auto& v : versions) {
      Config config = config_for(v.p);
      Session s(config);
      std::vector<Bytes> pool = v.seeds;
      if (v.p == Protocol::kFri27) for (auto& b : pool) b = unframe(b);
      double applied[kJoints] = {};
      FixedSource source;
      CommandSlot& command = source.slot;
      double robot_time = 0.0;
      for (size_t k = 0; k < v.seeds.size() && done < iterations; ++k, ++done) {
        // now and then a datagram again (duplicated, reordered) or oversized
        Bytes d = mut.below(20) == 0 ? v.seeds[k - std::min<size_t>(k, mut.below(5))] : v.seeds[k];
        if (mut.below(200) == 0) d.resize(kMaxDatagram + 1 + mut.below(100), 0);
        if (mut.below(2)) {
          if (v.p == Protocol::kFri27 && mut.below(10) < 7) {
            Bytes inner = unframe(d);
            mut.mutate(inner, pool);
            d = frame(inner);
          } else {
            mut.mutate(d, v.seeds);
          }
        }
        if (d.size() > kMaxDatagram + 200) d.resize(kMaxDatagram + 200);
        // the diagram's command: usually fresh, sometimes huge, NaN or stale
        switch (mut.below(8)) {
          case 0: command.valid = false; break;
          case 1: for (double& t : command.torque) t = (double(mut.below(2001)) - 1000.0); command.valid = true;
                  command.stamp = robot_time; break;
          case 2: command.torque[mut.below(7)] = std::numeric_limits<double>::quiet_NaN(); command.valid = true;
                  break;
          case 3: command.stamp = robot_time - 0.001 * double(mut.below(200)); command.valid = true; break;
          default: for (double& t : command.torque) t = 20.0 * std::sin(0.01 * double(done) + t);
                   command.valid = true; command.stamp = robot_time;
        }
        if (k + 25 >= v.seeds.size()) s.request_fade_out();
        bool from_robot = mut.below(20) != 0;
        bool may_reply = mut.below(10) != 0;
        uint64_t before[cCount];
        std::memcpy(before, s.counters, sizeof before);
        size_t n = 0;
        Record rec;
        source.published = false;
        s.handle(d.data(), d.size(), from_robot, 1e-3 * double(k), may_reply, &source, reply, &n, &rec);
        if (n) s.sent(true, 0.0);
        if (source.published) robot_time = source.last.robot_time;
        // every datagram counted once, under the right heading
        const uint64_t* c = s.counters;
        if (c[cReceived] != before[cReceived] + 1) fail("received not counted", done);
        uint64_t outcome = c[cForeign] + c[cMalformed] + c[cStale] + c[cReordered] + c[cImplausible] + c[cUsed];
        if (outcome != c[cReceived]) fail("a datagram counted under no (or two) outcomes", done);
        uint64_t reasons = 0;
        for (int r = 0; r < int(DecodeError::kCount); ++r) reasons += c[cMalformedBase + r];
        if (reasons != c[cMalformed] || c[cMalformedBase] != 0) fail("malformed reasons do not add up", done);
        int disp = int(rec.disposition);
        int moved = c[cForeign] > before[cForeign] ? kForeign : c[cMalformed] > before[cMalformed] ? kMalformed
                  : c[cStale] > before[cStale] ? kStale : c[cReordered] > before[cReordered] ? kReordered
                  : c[cImplausible] > before[cImplausible] ? kImplausible : kUsed;
        bool used_kind = disp == kUsed || disp == kRestart || disp == kReanchored || disp == kSkipped;
        if (moved == kUsed ? !used_kind : disp != moved) fail("disposition differs from the counter", done);
        if (disp == kUsed || disp == kRestart || disp == kReanchored || disp == kSkipped) ++accepted;
        // the reply: well formed, torque finite, clamped, rate-limited
        if (n) {
          ++replies;
          if (n > kMaxDatagram) fail("reply larger than 1500 bytes", done);
          double torque[kJoints];
          bool has = false;
          if (!reply_torque(v.p, reply, n, torque, &has)) fail("reply frame or jointTorque malformed", done);
          if (has) {
            ++torque_replies;
            for (int i = 0; i < kJoints; ++i) {
              if (!std::isfinite(torque[i])) fail("torque not finite", done);
              if (std::fabs(torque[i]) > config.max_torque[i] + 1e-9) fail("torque beyond max_torque", done);
              double step = std::fabs(torque[i] - applied[i]);
              max_step_seen = std::max(max_step_seen, step);
              if (step > config.max_torque_step + 1e-9) { fail("torque changed beyond the rate limit", done); if (getenv("FUZZ_DEBUG")) std::fprintf(stderr, "  joint %d %g -> %g state %g disp %g k %zu gate %g wd %g\n", i, applied[i], torque[i], rec.session_state, rec.disposition, k, rec.gate, rec.watchdog); }
              applied[i] = torque[i];
            }
          } else {
            for (double& a : applied) a = 0.0;  // no torque field: the robot applies none
          }
        }
      }
      for (int i = 0; i < cCount; ++i) totals[i] += s.counters[i];
    }
  }
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("fri_core_fuzz: %llu datagrams (seed %llu) in %.1f s: %llu accepted, %llu replies "
              "(%llu with torque, largest step %.3f N m)\n",
              (unsigned long long)done, (unsigned long long)seed, seconds, (unsigned long long)accepted,
              (unsigned long long)replies, (unsigned long long)torque_replies, max_step_seen);
  std::printf("  rejected:");
  for (int i : {int(cForeign), int(cStale), int(cReordered), int(cImplausible), int(cMalformed)})
    std::printf(" %s %llu", counter_name(i), (unsigned long long)totals[i]);
  std::printf("\n  malformed by reason:");
  for (int r = 1; r < int(DecodeError::kCount); ++r)
    std::printf(" %s %llu", decode_error_name(DecodeError(r)), (unsigned long long)totals[cMalformedBase + r]);
  std::printf("\n  %s\n", failures ? "FAILED" : "every check held");
  return failures ? 1 : 0;
}
