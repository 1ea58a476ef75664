// FRI wire format: a hand-written proto2 decoder for the monitoring message
// and encoder for the command message, for the three wire generations the
// Python codec (drake_energy_ctrl/stations/fri/codec.py) handles: FRI 1.x (raw), 2.5
// (raw, v2 schema) and 2.7 ([u32 LE length][message][u32 LE CRC-32]).
//
// The schema is fixed (fri_messages.proto, fri_messages_v2.proto beside the
// Python codec), so the decoder is a direct walk over the wire with bounds
// checks on every read; it accepts and rejects exactly what the Python codec
// (Google protobuf underneath) accepts and rejects, which the tests check on
// every message kind and on mutated datagrams.  No allocation: every field
// lands in a fixed-size struct.
#pragma once

#include <cstddef>
#include <cstdint>

namespace fri_core {

constexpr int kJoints = 7;
constexpr uint32_t kMonitoringId = 0x245142;
constexpr uint32_t kCommandId = 0x34001;
constexpr size_t kMaxDatagram = 1500;

enum class Protocol : int { kFri1 = 0, kFri25 = 1, kFri27 = 2 };

// Why a datagram was rejected (counted per reason by the core).
enum class DecodeError : int {
  kNone = 0,
  kEmpty,            // zero bytes
  kTooLarge,         // more than 1500 bytes
  kFrame,            // 2.7 framing: short, length field or CRC-32 mismatch
  kProtobuf,         // not valid protobuf (truncated, bad wire type, bad varint)
  kMissingRequired,  // a required field absent (or an unknown enum value in one)
  kMessageId,        // header.messageIdentifier is not 0x245142
  kJointCount,       // a JointValues without exactly 7 values
  kNonFinite,        // a non-finite joint value, force or tracking performance
  kCount
};
const char* decode_error_name(DecodeError e);

struct Joints {
  bool present = false;
  int count = 0;            // values seen on the wire (merged occurrences add up)
  double value[kJoints] = {};
  double sum = 0.0;         // sequential sum of every value (the oracle's finiteness test)
};

struct Monitoring {
  uint32_t message_identifier = 0, sequence_counter = 0, reflected_sequence_counter = 0;
  bool has_connection = false;
  int session_state = 0, quality = 0;
  bool has_send_period = false, has_receive_multiplier = false;
  uint32_t send_period_ms = 0, receive_multiplier = 0;
  bool has_robot_info = false;
  bool has_number_of_joints = false, has_safety_state = false, has_operation_mode = false,
       has_control_mode = false;
  int32_t number_of_joints = 0;
  int safety_state = 0, operation_mode = 0, control_mode = 0;
  int drive_state_count = 0;
  uint8_t drive_states[kMaxDatagram] = {};
  bool has_monitor_data = false;
  Joints measured_q, measured_tau, commanded_q, commanded_tau, external_tau;
  bool has_external_force = false;
  int external_force_count = 0;
  double external_force[6] = {};
  double external_force_sum = 0.0;
  bool has_timestamp = false;
  uint32_t ts_sec = 0, ts_nsec = 0;
  bool has_ipo = false;
  Joints ipo_q;
  bool has_client_command_mode = false, has_overlay_type = false, has_tracking = false;
  int client_command_mode = 0, overlay_type = 0;
  double tracking_performance = 0.0;
};

// Decode one datagram; on success returns kNone and fills *out.
DecodeError decode_monitoring(Protocol protocol, const uint8_t* data, size_t size, Monitoring* out);

struct Command {
  uint32_t sequence_counter = 0, reflected_sequence_counter = 0;
  uint32_t message_identifier = kCommandId;
  bool has_position = false, has_torque = false, has_wrench = false;
  double position[kJoints] = {}, torque[kJoints] = {}, wrench[6] = {};
};

// Encode one command into buf (capacity >= kMaxDatagram); returns its size.
size_t encode_command(Protocol protocol, const Command& command, uint8_t* buf);

uint32_t crc32(const uint8_t* data, size_t size);

}  // namespace fri_core
