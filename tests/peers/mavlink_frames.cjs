// Frames made by an independent MAVLink implementation (node-mavlink and mavlink-mappings from
// npm, installed by the test command), for tests/test_serial_codecs.cpp to decode: one JSON object
// per line with the frame's bytes in hex and the fields that were put in it.
//
//   node mavlink_frames.cjs
'use strict';
const { MavLinkProtocolV1, MavLinkProtocolV2, common, minimal } = require('node-mavlink');

const out = [];
function emit(kind, message, protocol, seq, fields, sign) {
  let buffer = protocol.serialize(message, seq);
  if (sign) buffer = protocol.sign(buffer, 7, Buffer.alloc(32, 0x42));
  out.push({ kind, hex: buffer.toString('hex'), seq, sysid: protocol.sysid, compid: protocol.compid, fields, signed: !!sign });
}

// A deterministic spread of values, the extremes among them.
const values = [[0, 0, 0, 0, 0, 0], [-32768, 32767, 1, -1, 16384, -16384], [-1032, 148, 16236, -25, 41, -12],
                [12, -7, 2048, 300, -300, 5]];
let seq = 250;  // wraps past 255
for (const [k, v] of values.entries()) {
  const v2 = new MavLinkProtocolV2(1, 1);
  const raw = new common.RawImu();
  raw.timeUsec = BigInt(1000000 + 1000 * k);
  [raw.xacc, raw.yacc, raw.zacc, raw.xgyro, raw.ygyro, raw.zgyro] = v;
  raw.xmag = 100; raw.ymag = -100; raw.zmag = 50;
  raw.id = 0;
  raw.temperature = k === 0 ? 0 : 2500 + k;
  // One signed frame: its protocol sets the signed flag, which the checksum covers.
  const signed = k === 2;
  emit('raw_imu', raw, signed ? new MavLinkProtocolV2(1, 1, MavLinkProtocolV2.IFLAG_SIGNED) : v2, seq++ & 255,
       { time_usec: 1000000 + 1000 * k, values: v, temp_cdeg: raw.temperature }, signed);

  const scaled = new common.ScaledImu2();
  scaled.timeBootMs = 5000 + k;
  [scaled.xacc, scaled.yacc, scaled.zacc, scaled.xgyro, scaled.ygyro, scaled.zgyro] = v;
  scaled.xmag = 0; scaled.ymag = 0; scaled.zmag = 0;
  scaled.temperature = 2400;
  emit('scaled_imu2', scaled, v2, seq++ & 255, { time_boot_ms: 5000 + k, values: v, temp_cdeg: 2400 }, false);

  const hr = new common.HighresImu();
  hr.timeUsec = BigInt(2000000 + k);
  const si = v.map((x, i) => (i < 3 ? x / 2048 * 9.80665 : x / 16.4 * Math.PI / 180));
  [hr.xacc, hr.yacc, hr.zacc, hr.xgyro, hr.ygyro, hr.zgyro] = si;
  hr.xmag = 0.2; hr.ymag = -0.1; hr.zmag = 0.4;
  hr.absPressure = 1013.25; hr.diffPressure = 0; hr.pressureAlt = 10; hr.temperature = 31.5;
  hr.fieldsUpdated = 0x1fff;
  hr.id = 0;
  emit('highres_imu', hr, v2, seq++ & 255, { time_usec: 2000000 + k, values: si, temp_c: 31.5 }, false);
}
// MAVLink v1 frames of the same message: skipped and counted.
const v1 = new MavLinkProtocolV1(1, 1);
const old = new common.RawImu();
old.timeUsec = BigInt(7); old.xacc = 1; old.yacc = 2; old.zacc = 3; old.xgyro = 4; old.ygyro = 5; old.zgyro = 6;
old.xmag = 0; old.ymag = 0; old.zmag = 0; old.id = 0; old.temperature = 0;
emit('v1_raw_imu', old, v1, 9, {}, false);
// A message calbench does not read (HEARTBEAT), from the same sender.
const hb = new minimal.Heartbeat();
hb.type = 2; hb.autopilot = 3; hb.baseMode = 0; hb.customMode = 0; hb.systemStatus = 4; hb.mavlinkVersion = 3;
emit('heartbeat', hb, new MavLinkProtocolV2(1, 1), 10, {}, false);
for (const o of out) process.stdout.write(JSON.stringify(o) + '\n');
