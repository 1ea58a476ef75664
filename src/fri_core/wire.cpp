// See wire.hpp.  Proto2 rules followed here, as Google protobuf applies them
// to the schemas beside the Python codec:
// - a known field arriving with another wire type is an unknown field (skipped);
// - repeated doubles and enums accept both the packed and the unpacked form;
// - a message field seen twice is merged (repeated values append);
// - a closed enum with a value outside the enum is an unknown field (so a
//   required enum with such a value is missing);
// - unknown fields, groups included, are skipped; wire types 6 and 7, a
//   field number 0, a varint over 10 bytes or a length past the end fail.
#include "wire.hpp"

#include <cmath>
#include <cstring>

namespace fri_core {

const char* decode_error_name(DecodeError e) {
  switch (e) {
    case DecodeError::kNone: return "none";
    case DecodeError::kEmpty: return "empty";
    case DecodeError::kTooLarge: return "too_large";
    case DecodeError::kFrame: return "frame";
    case DecodeError::kProtobuf: return "protobuf";
    case DecodeError::kMissingRequired: return "missing_required";
    case DecodeError::kMessageId: return "message_id";
    case DecodeError::kJointCount: return "joint_count";
    case DecodeError::kNonFinite: return "non_finite";
    default: return "unknown";
  }
}

namespace {

struct Reader {
  const uint8_t* p;
  const uint8_t* end;
  bool ok = true;
  bool done() const { return p >= end; }
  bool varint(uint64_t* v) {
    uint64_t result = 0;
    for (int i = 0; i < 10; ++i) {
      if (p >= end) return ok = false;
      uint8_t b = *p++;
      result |= uint64_t(b & 0x7f) << (7 * i);
      if (!(b & 0x80)) { *v = result; return true; }
    }
    return ok = false;
  }
  bool fixed64(double* d) {
    if (end - p < 8) return ok = false;
    uint64_t bits = 0;
    for (int i = 7; i >= 0; --i) bits = (bits << 8) | p[i];
    std::memcpy(d, &bits, 8);
    p += 8;
    return true;
  }
  bool bytes(Reader* sub) {
    uint64_t n;
    if (!varint(&n)) return false;
    if (n > uint64_t(end - p) || n > 0x7fffffffu) return ok = false;
    sub->p = p;
    sub->end = p + n;
    sub->ok = true;
    p += n;
    return true;
  }
  // Tag: field number >= 1, wire type 0..5; returns false at a bad tag.
  bool tag(uint32_t* field, int* wire) {
    uint64_t t;
    if (!varint(&t)) return false;
    if (t > 0xffffffffu) return ok = false;
    *field = uint32_t(t >> 3);
    *wire = int(t & 7);
    if (*field == 0 || *wire > 5) return ok = false;
    return true;
  }
  bool skip(uint32_t field, int wire, int depth = 0);
};

bool Reader::skip(uint32_t field, int wire, int depth) {
  uint64_t v;
  Reader sub{nullptr, nullptr};
  switch (wire) {
    case 0: return varint(&v);
    case 1: if (end - p < 8) return ok = false; p += 8; return true;
    case 5: if (end - p < 4) return ok = false; p += 4; return true;
    case 2: return bytes(&sub);
    case 3: {
      if (depth > 90) return ok = false;
      while (true) {
        uint32_t f; int w;
        if (!tag(&f, &w)) return false;
        if (w == 4) {
          if (f != field) return ok = false;
          return true;
        }
        if (!skip(f, w, depth + 1)) return false;
      }
    }
    default: return ok = false;  // an end group with no start
  }
}

// Reads the fields of one message; handler(field, wire, reader) returns
// 1 = consumed, 0 = unknown (skip), -1 = error.
template <class Handler>
bool walk(Reader r, Handler handler) {
  while (!r.done()) {
    uint32_t field; int wire;
    if (!r.tag(&field, &wire)) return false;
    if (wire == 4) return false;  // end group outside a group
    int h = handler(field, wire, r);
    if (h < 0 || !r.ok) return false;
    if (h == 0 && !r.skip(field, wire)) return false;
  }
  return r.ok;
}

inline int32_t as_int32(uint64_t v) { return int32_t(uint32_t(v)); }

// Repeated double (packed or not) appended through add(value).
template <class Add>
int repeated_double(int wire, Reader& r, Add add) {
  if (wire == 1) {
    double d;
    if (!r.fixed64(&d)) return -1;
    add(d);
    return 1;
  }
  if (wire == 2) {
    Reader sub{nullptr, nullptr};
    if (!r.bytes(&sub)) return -1;
    if ((sub.end - sub.p) % 8 != 0) return -1;
    while (!sub.done()) {
      double d;
      sub.fixed64(&d);
      add(d);
    }
    return 1;
  }
  return 0;
}

int joints(int wire, Reader& r, Joints* j) {
  if (wire != 2) return 0;
  Reader sub{nullptr, nullptr};
  if (!r.bytes(&sub)) return -1;
  j->present = true;
  bool ok = walk(sub, [&](uint32_t f, int w, Reader& rr) -> int {
    if (f != 1) return 0;
    return repeated_double(w, rr, [&](double d) {
      if (j->count < kJoints) j->value[j->count] = d;
      j->sum += d;
      ++j->count;
    });
  });
  return ok ? 1 : -1;
}

// A message field of a message we only validate (required fields) and skip.
struct TimeStampSeen { bool present = false, sec = false, nsec = false; uint32_t s = 0, ns = 0; };
struct TransformSeen { bool present = false, name = false; TimeStampSeen ts; };
struct RedundancySeen { bool present = false, strategy = false, value = false; };

int timestamp(int wire, Reader& r, TimeStampSeen* t) {
  if (wire != 2) return 0;
  Reader sub{nullptr, nullptr};
  if (!r.bytes(&sub)) return -1;
  t->present = true;
  bool ok = walk(sub, [&](uint32_t f, int w, Reader& rr) -> int {
    if (w != 0 || (f != 1 && f != 2)) return 0;
    uint64_t v;
    if (!rr.varint(&v)) return -1;
    if (f == 1) { t->sec = true; t->s = uint32_t(v); } else { t->nsec = true; t->ns = uint32_t(v); }
    return 1;
  });
  return ok ? 1 : -1;
}

bool timestamp_complete(const TimeStampSeen& t) { return !t.present || (t.sec && t.nsec); }

int transform(int wire, Reader& r, TransformSeen* t) {
  if (wire != 2) return 0;
  Reader sub{nullptr, nullptr};
  if (!r.bytes(&sub)) return -1;
  t->present = true;
  bool ok = walk(sub, [&](uint32_t f, int w, Reader& rr) -> int {
    if (f == 1 && w == 2) { Reader s{nullptr, nullptr}; if (!rr.bytes(&s)) return -1; t->name = true; return 1; }
    if (f == 2) return repeated_double(w, rr, [](double) {});
    if (f == 3) return timestamp(w, rr, &t->ts);
    return 0;
  });
  return ok ? 1 : -1;
}

bool transform_complete(const TransformSeen& t) { return !t.present || (t.name && timestamp_complete(t.ts)); }

int redundancy(int wire, Reader& r, RedundancySeen* t) {
  if (wire != 2) return 0;
  Reader sub{nullptr, nullptr};
  if (!r.bytes(&sub)) return -1;
  t->present = true;
  bool ok = walk(sub, [&](uint32_t f, int w, Reader& rr) -> int {
    if (f == 1 && w == 0) {
      uint64_t v;
      if (!rr.varint(&v)) return -1;
      int32_t e = as_int32(v);
      if (e == 0 || e == 4) t->strategy = true;
      return 1;
    }
    if (f == 2 && w == 1) { double d; if (!rr.fixed64(&d)) return -1; t->value = true; return 1; }
    return 0;
  });
  return ok ? 1 : -1;
}

bool redundancy_complete(const RedundancySeen& t) { return !t.present || (t.strategy && t.value); }

// One FriIOValue (repeated: each occurrence is its own element); false if incomplete.
int io_value(int wire, Reader& r, bool* complete) {
  if (wire != 2) return 0;
  Reader sub{nullptr, nullptr};
  if (!r.bytes(&sub)) return -1;
  bool name = false, type = false, direction = false;
  bool ok = walk(sub, [&](uint32_t f, int w, Reader& rr) -> int {
    if (f == 1 && w == 2) { Reader s{nullptr, nullptr}; if (!rr.bytes(&s)) return -1; name = true; return 1; }
    if ((f == 2 || f == 3 || f == 4) && w == 0) {
      uint64_t v;
      if (!rr.varint(&v)) return -1;
      int32_t e = as_int32(v);
      if (f == 2 && e >= 0 && e <= 2) type = true;
      if (f == 3 && e >= 0 && e <= 1) direction = true;
      return 1;
    }
    if (f == 5 && w == 1) { double d; return rr.fixed64(&d) ? 1 : -1; }
    return 0;
  });
  if (!ok) return -1;
  if (!(name && type && direction)) *complete = false;
  return 1;
}

// An optional enum field: set only when the value is one of [lo, hi].
int enum_field(int wire, Reader& r, int lo, int hi, bool* has, int* value) {
  if (wire != 0) return 0;
  uint64_t v;
  if (!r.varint(&v)) return -1;
  int32_t e = as_int32(v);
  if (e >= lo && e <= hi) { *has = true; *value = e; }
  return 1;
}

struct Seen {
  bool header = false, msgid = false, seq = false, refl = false;
  bool state = false, quality = false;
  TimeStampSeen monitor_ts;
  TransformSeen measured_pose, ipo_pose;
  RedundancySeen measured_redundancy, ipo_redundancy;
  bool elements_complete = true;  // every repeated transformation / IO value
};

bool parse_monitoring(bool v2, Reader top, Monitoring* m, Seen* s) {
  return walk(top, [&](uint32_t f, int w, Reader& r) -> int {
    Reader sub{nullptr, nullptr};
    switch (f) {
      case 1:  // header
        if (w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        s->header = true;
        return walk(sub, [&](uint32_t hf, int hw, Reader& hr) -> int {
          if (hw != 0 || hf < 1 || hf > 3) return 0;
          uint64_t v;
          if (!hr.varint(&v)) return -1;
          if (hf == 1) { s->msgid = true; m->message_identifier = uint32_t(v); }
          if (hf == 2) { s->seq = true; m->sequence_counter = uint32_t(v); }
          if (hf == 3) { s->refl = true; m->reflected_sequence_counter = uint32_t(v); }
          return 1;
        }) ? 1 : -1;
      case 2:  // robotInfo
        if (w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        m->has_robot_info = true;
        return walk(sub, [&](uint32_t rf, int rw, Reader& rr) -> int {
          switch (rf) {
            case 1: {
              if (rw != 0) return 0;
              uint64_t v;
              if (!rr.varint(&v)) return -1;
              m->has_number_of_joints = true;
              m->number_of_joints = as_int32(v);
              return 1;
            }
            case 2: return enum_field(rw, rr, 0, 3, &m->has_safety_state, &m->safety_state);
            case 5: {
              auto add = [&](uint64_t v) {
                int32_t e = as_int32(v);
                if (e >= 0 && e <= 2 && m->drive_state_count < int(kMaxDatagram))
                  m->drive_states[m->drive_state_count++] = uint8_t(e);
              };
              if (rw == 0) { uint64_t v; if (!rr.varint(&v)) return -1; add(v); return 1; }
              if (rw == 2) {
                Reader pk{nullptr, nullptr};
                if (!rr.bytes(&pk)) return -1;
                while (!pk.done()) { uint64_t v; if (!pk.varint(&v)) return -1; add(v); }
                return 1;
              }
              return 0;
            }
            case 6: return enum_field(rw, rr, 0, 2, &m->has_operation_mode, &m->operation_mode);
            case 7: return enum_field(rw, rr, 0, 3, &m->has_control_mode, &m->control_mode);
            default: return 0;
          }
        }) ? 1 : -1;
      case 3:  // monitorData
        if (w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        m->has_monitor_data = true;
        return walk(sub, [&](uint32_t df, int dw, Reader& dr) -> int {
          switch (df) {
            case 1: return joints(dw, dr, &m->measured_q);
            case 2: return joints(dw, dr, &m->measured_tau);
            case 3: return v2 ? 0 : joints(dw, dr, &m->commanded_q);
            case 4: return joints(dw, dr, &m->commanded_tau);
            case 5: return joints(dw, dr, &m->external_tau);
            case 6: {
              if (!v2 || dw != 2) return 0;
              Reader cv{nullptr, nullptr};
              if (!dr.bytes(&cv)) return -1;
              m->has_external_force = true;
              return walk(cv, [&](uint32_t cf, int cw, Reader& cr) -> int {
                if (cf != 1) return 0;
                return repeated_double(cw, cr, [&](double d) {
                  if (m->external_force_count < 6) m->external_force[m->external_force_count] = d;
                  m->external_force_sum += d;
                  ++m->external_force_count;
                });
              }) ? 1 : -1;
            }
            case 8: return io_value(dw, dr, &s->elements_complete);
            case 9: return v2 ? transform(dw, dr, &s->measured_pose) : 0;
            case 10: return v2 ? redundancy(dw, dr, &s->measured_redundancy) : 0;
            case 15: return timestamp(dw, dr, &s->monitor_ts);
            default: return 0;
          }
        }) ? 1 : -1;
      case 4:  // connectionInfo
        if (w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        m->has_connection = true;
        return walk(sub, [&](uint32_t cf, int cw, Reader& cr) -> int {
          if (cw != 0 || cf < 1 || cf > 4) return 0;
          uint64_t v;
          if (!cr.varint(&v)) return -1;
          int32_t e = as_int32(v);
          if (cf == 1 && e >= 0 && e <= 4) { s->state = true; m->session_state = e; }
          if (cf == 2 && e >= 0 && e <= 3) { s->quality = true; m->quality = e; }
          if (cf == 3) { m->has_send_period = true; m->send_period_ms = uint32_t(v); }
          if (cf == 4) { m->has_receive_multiplier = true; m->receive_multiplier = uint32_t(v); }
          return 1;
        }) ? 1 : -1;
      case 5:  // ipoData
        if (w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        m->has_ipo = true;
        return walk(sub, [&](uint32_t pf, int pw, Reader& pr) -> int {
          switch (pf) {
            case 1: return joints(pw, pr, &m->ipo_q);
            case 2: return v2 ? transform(pw, pr, &s->ipo_pose) : 0;
            case 3: return v2 ? redundancy(pw, pr, &s->ipo_redundancy) : 0;
            case 10: return enum_field(pw, pr, 0, v2 ? 4 : 3, &m->has_client_command_mode, &m->client_command_mode);
            case 11: return enum_field(pw, pr, 0, 2, &m->has_overlay_type, &m->overlay_type);
            case 12: {
              if (pw != 1) return 0;
              double d;
              if (!pr.fixed64(&d)) return -1;
              m->has_tracking = true;
              m->tracking_performance = d;
              return 1;
            }
            default: return 0;
          }
        }) ? 1 : -1;
      case 6: {  // requestedTransformations: each element on its own
        TransformSeen t;
        int h = transform(w, r, &t);
        if (h == 1 && !transform_complete(t)) s->elements_complete = false;
        return h;
      }
      case 15: {  // endOfMessageData (1.x only): validated, not used
        if (v2 || w != 2) return 0;
        if (!r.bytes(&sub)) return -1;
        return walk(sub, [&](uint32_t ef, int ew, Reader& er) -> int {
          if (ef == 1 && ew == 0) { uint64_t v; return er.varint(&v) ? 1 : -1; }
          if (ef == 2 && ew == 2) {
            Reader ck{nullptr, nullptr};
            if (!er.bytes(&ck)) return -1;
            return walk(ck, [&](uint32_t kf, int kw, Reader& kr) -> int {
              if (kf == 1 && kw == 0) { uint64_t v; return kr.varint(&v) ? 1 : -1; }
              return 0;
            }) ? 1 : -1;
          }
          return 0;
        }) ? 1 : -1;
      }
      default: return 0;
    }
  });
}

uint32_t crc_table[256];
bool crc_ready = [] {
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    crc_table[i] = c;
  }
  return true;
}();

DecodeError check_joints(const Joints& j) {
  if (!j.present) return DecodeError::kNone;
  if (j.count != kJoints) return DecodeError::kJointCount;
  if (!std::isfinite(j.sum)) return DecodeError::kNonFinite;
  return DecodeError::kNone;
}

}  // namespace

uint32_t crc32(const uint8_t* data, size_t size) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < size; ++i) c = crc_table[(c ^ data[i]) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

static uint32_t load_u32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

DecodeError decode_monitoring(Protocol protocol, const uint8_t* data, size_t size, Monitoring* out) {
  *out = Monitoring();
  if (size == 0) return DecodeError::kEmpty;
  if (size > kMaxDatagram) return DecodeError::kTooLarge;
  const uint8_t* payload = data;
  size_t length = size;
  if (protocol == Protocol::kFri27) {
    if (size < 8) return DecodeError::kFrame;
    uint32_t n = load_u32(data);
    if (n != size - 8) return DecodeError::kFrame;
    payload = data + 4;
    length = n;
    if (load_u32(data + 4 + n) != crc32(payload, length)) return DecodeError::kFrame;
  }
  Seen seen;
  Reader top{payload, payload + length};
  bool v2 = protocol != Protocol::kFri1;
  if (!parse_monitoring(v2, top, out, &seen)) return DecodeError::kProtobuf;
  bool complete = seen.header && seen.msgid && seen.seq && seen.refl &&
                  (!out->has_connection || (seen.state && seen.quality)) &&
                  timestamp_complete(seen.monitor_ts) && transform_complete(seen.measured_pose) &&
                  transform_complete(seen.ipo_pose) && redundancy_complete(seen.measured_redundancy) &&
                  redundancy_complete(seen.ipo_redundancy) && seen.elements_complete;
  if (!complete) return DecodeError::kMissingRequired;
  if (seen.monitor_ts.present) {
    out->has_timestamp = true;
    out->ts_sec = seen.monitor_ts.s;
    out->ts_nsec = seen.monitor_ts.ns;
  }
  if (out->message_identifier != kMonitoringId) return DecodeError::kMessageId;
  if (out->has_monitor_data) {
    const Joints* order[] = {&out->measured_q, &out->measured_tau, &out->commanded_tau, &out->external_tau};
    for (const Joints* j : order) {
      DecodeError e = check_joints(*j);
      if (e != DecodeError::kNone) return e;
    }
    if (protocol == Protocol::kFri1) {
      DecodeError e = check_joints(out->commanded_q);
      if (e != DecodeError::kNone) return e;
    }
    if (protocol == Protocol::kFri27 && out->has_external_force &&
        (out->external_force_count != 6 || !std::isfinite(out->external_force_sum)))
      return DecodeError::kNonFinite;
  } else {
    out->measured_q = out->measured_tau = out->commanded_q = out->commanded_tau = out->external_tau = Joints();
  }
  if (protocol != Protocol::kFri1 || !out->has_monitor_data) {
    if (protocol != Protocol::kFri1) out->commanded_q = Joints();
  }
  if (protocol != Protocol::kFri27) out->has_external_force = false;
  if (out->has_ipo) {
    DecodeError e = check_joints(out->ipo_q);
    if (e != DecodeError::kNone) return e;
    if (out->has_tracking && !std::isfinite(out->tracking_performance)) return DecodeError::kNonFinite;
  }
  return DecodeError::kNone;
}

// ----------------------------------------------------------------- encoder

namespace {

struct Writer {
  uint8_t* p;
  void byte(uint8_t b) { *p++ = b; }
  void varint(uint64_t v) {
    while (v >= 0x80) { byte(uint8_t(v) | 0x80); v >>= 7; }
    byte(uint8_t(v));
  }
  void dbl(double d) {
    uint64_t bits;
    std::memcpy(&bits, &d, 8);
    for (int i = 0; i < 8; ++i) byte(uint8_t(bits >> (8 * i)));
  }
};

size_t varint_size(uint64_t v) {
  size_t n = 1;
  while (v >= 0x80) { v >>= 7; ++n; }
  return n;
}

}  // namespace

size_t encode_command(Protocol protocol, const Command& c, uint8_t* buf) {
  uint8_t* start = buf + (protocol == Protocol::kFri27 ? 4 : 0);
  Writer w{start};
  size_t header = 3 + varint_size(c.message_identifier) + varint_size(c.sequence_counter) +
                  varint_size(c.reflected_sequence_counter);
  w.byte(0x0a);
  w.varint(header);
  w.byte(0x08); w.varint(c.message_identifier);
  w.byte(0x10); w.varint(c.sequence_counter);
  w.byte(0x18); w.varint(c.reflected_sequence_counter);
  if (c.has_position || c.has_torque || c.has_wrench) {
    size_t body = (c.has_position ? 2 + 63 : 0) + (c.has_wrench ? 2 + 50 : 0) + (c.has_torque ? 2 + 63 : 0);
    w.byte(0x12);
    w.varint(body);
    if (c.has_position) {
      w.byte(0x0a); w.byte(63);
      for (double v : c.position) { w.byte(0x09); w.dbl(v); }
    }
    if (c.has_wrench) {
      w.byte(0x12); w.byte(50); w.byte(0x0a); w.byte(48);
      for (double v : c.wrench) w.dbl(v);
    }
    if (c.has_torque) {
      w.byte(0x1a); w.byte(63);
      for (double v : c.torque) { w.byte(0x09); w.dbl(v); }
    }
  }
  size_t n = size_t(w.p - start);
  if (protocol != Protocol::kFri27) return n;
  for (int i = 0; i < 4; ++i) buf[i] = uint8_t(n >> (8 * i));
  uint32_t crc = crc32(start, n);
  for (int i = 0; i < 4; ++i) w.byte(uint8_t(crc >> (8 * i)));
  return n + 8;
}

}  // namespace fri_core
