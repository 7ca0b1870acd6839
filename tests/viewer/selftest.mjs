#!/usr/bin/env node
// Self-test of check-recordings.mjs on MCAP files written here, at test time, with the npm
// @mcap/core writer (zstd chunks): a good recording (hilrig-like JSON channels plus
// foxglove.FrameTransforms, foxglove.SceneUpdate and foxglove.Log, and a ros1 channel as format 3
// writes them) that must pass, and bad ones that must fail with the expected problems. Optional arguments: recordings known to fail with
// hilrig's three known problem kinds (the goldens recorded before the writer fix).
//   node selftest.mjs [--keep DIR] [KNOWN-BAD.mcap...]
// Exit status 0 when every expectation holds.
import { execFileSync } from "node:child_process";
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const require = createRequire(import.meta.url);
const { McapWriter } = require("@mcap/core");
const zstd = require("@foxglove/wasm-zstd");
const fox = require("@foxglove/schemas/jsonschema");
await zstd.isLoaded;
const HERE = dirname(fileURLToPath(import.meta.url));

const args = process.argv.slice(2);
let keep;
if (args[0] === "--keep") {
  keep = args[1];
  args.splice(0, 2);
}
const dir = keep ?? mkdtempSync(join(tmpdir(), "hilrig-viewer-selftest-"));
mkdirSync(dir, { recursive: true });

const te = new TextEncoder();
const bytes = (v) => (v instanceof Uint8Array ? v : te.encode(typeof v === "string" ? v : JSON.stringify(v)));
const foxText = (name) => `${JSON.stringify(fox[name], null, 2)}\n`; // as vendored in recording/schemas/foxglove

async function writeMcap(file, channels, { ticks = 50 } = {}) {
  const parts = [];
  let pos = 0n;
  const writable = {
    position: () => pos,
    write: async (buf) => {
      parts.push(buf.slice());
      pos += BigInt(buf.byteLength);
    },
  };
  const w = new McapWriter({
    writable,
    chunkSize: 4096,
    compressChunk: (data) => ({ compression: "zstd", compressedData: zstd.compress(data, 3) }),
  });
  await w.start({ profile: "", library: "hilrig viewer selftest" });
  const ids = [];
  for (const c of channels) {
    const ros1 = c.encoding === "ros1";
    const schemaId = c.schema
      ? await w.registerSchema({ name: c.schema.name, encoding: c.schema.encoding ?? (ros1 ? "ros1msg" : "jsonschema"), data: bytes(c.schema.text) })
      : 0;
    ids.push(await w.registerChannel({ topic: c.topic, messageEncoding: c.encoding ?? "json", schemaId, metadata: new Map() }));
  }
  for (let k = 0; k < ticks; k++) {
    const ns = BigInt(k) * 10_000_000n;
    for (const [i, c] of channels.entries()) {
      const m = c.message(k, ns);
      if (m === undefined) continue;
      await w.addMessage({ channelId: ids[i], sequence: k, logTime: ns, publishTime: ns, data: bytes(m) });
    }
  }
  await w.addMetadata({ name: "hilrig", metadata: new Map([["selftest", "1"]]) });
  await w.end();
  writeFileSync(file, Buffer.concat(parts));
  return file;
}

const time = (ns) => ({ sec: Number(ns / 1_000_000_000n), nsec: Number(ns % 1_000_000_000n) });
const pose = { position: { x: 0, y: 0, z: 0 }, orientation: { x: 0, y: 0, z: 0, w: 1 } };
const stateSchema = {
  $schema: "https://json-schema.org/draft/2020-12/schema",
  title: "hilrig.PlantState",
  type: "object",
  properties: {
    timestamp: {
      type: "object",
      properties: { sec: { type: "integer", minimum: 0 }, nsec: { type: "integer", minimum: 0, maximum: 999999999 } },
      required: ["sec", "nsec"],
    },
    tick: { type: "integer", format: "uint64", minimum: 0 },
    t: { type: "number", format: "double" },
    q: { type: "array", items: { type: "number" }, minItems: 2, maxItems: 2 },
    applied_command: { type: "integer", minimum: 0 },
    fault: { type: "boolean" },
    law: { type: "string" },
  },
  required: ["timestamp", "tick", "t", "q", "fault", "law"],
  additionalProperties: false,
};
const state = (k, ns) => ({
  timestamp: time(ns),
  tick: k,
  t: k * 0.01,
  q: [Math.sin(k * 0.01), 1],
  ...(k > 0 ? { applied_command: k - 1 } : {}), // absent, not null, before the first command
  fault: false,
  law: "rfpt",
});
const tf = (k, ns) => ({
  transforms: [
    { timestamp: time(ns), parent_frame_id: "world", child_frame_id: "wheel", translation: { x: 0, y: 0, z: 0 }, rotation: { x: 0, y: 0, z: Math.sin(k * 0.005), w: Math.cos(k * 0.005) } },
    { timestamp: time(ns), parent_frame_id: "wheel", child_frame_id: "mass", translation: { x: 1, y: 0, z: 0 }, rotation: { x: 0, y: 0, z: 0, w: 1 } },
  ],
});
const scene = (k, ns) => ({
  deletions: [],
  entities: [
    {
      timestamp: time(ns), frame_id: "mass", id: "mass", lifetime: { sec: 0, nsec: 0 }, frame_locked: true, metadata: [],
      arrows: [], cubes: [], cylinders: [], lines: [], triangles: [], texts: [], models: [],
      spheres: [{ pose, size: { x: 0.2, y: 0.2, z: 0.2 }, color: { r: 1, g: 0.5, b: 0, a: 1 } }],
    },
  ],
});
const log = (k, ns) =>
  k % 10 === 0 ? { timestamp: time(ns), level: 2, message: `tick ${k}`, name: "rig", file: "selftest.mjs", line: k } : undefined;

// A raw sample as format 3 records it: a ROS 1 message of fixed-size fields, little-endian, no
// padding, the drive states as constants right before their field (26 bytes).
const rawDefinition = "# hilrig-like raw state\nuint64 tick\nfloat64[2] q\nuint8 SWITCHED_ON=3\nuint8 OPERATION_ENABLED=4\nuint8[2] drive_state\n";
const rawState = (k, extra = 0) => {
  const b = new DataView(new ArrayBuffer(26 + extra));
  b.setBigUint64(0, BigInt(k), true);
  b.setFloat64(8, Math.sin(k * 0.01), true);
  b.setFloat64(16, 1, true);
  b.setUint8(24, k > 2 ? 4 : 3);
  b.setUint8(25, 4);
  return new Uint8Array(b.buffer);
};

const good = () => [
  { topic: "/raw/state", encoding: "ros1", schema: { name: "hilrig/PlantStateV2", text: rawDefinition }, message: (k) => rawState(k) },
  { topic: "/plant/state", schema: { name: "hilrig.PlantState", text: JSON.stringify(stateSchema, null, 2) }, message: state },
  { topic: "/tf", schema: { name: "foxglove.FrameTransforms", text: foxText("FrameTransforms") }, message: tf },
  // compact, as the recorder writes it
  { topic: "/scene", schema: { name: "foxglove.SceneUpdate", text: JSON.stringify(fox.SceneUpdate) }, message: scene },
  { topic: "/rig/log", schema: { name: "foxglove.Log", text: foxText("Log") }, message: log },
];

const badSchema = {
  $schema: "https://json-schema.org/draft/2020-12/schema",
  title: "hilrig.Bad",
  type: "object",
  $defs: { V: { type: "object", properties: { x: { type: "number" } } } },
  properties: {
    list: { type: ["integer", "null"] },
    none: { description: "no type" },
    nul: { type: "null" },
    ref: { $ref: "#/$defs/V" },
    any: { anyOf: [{ type: "number" }, { type: "string" }] },
    all: { type: "object", allOf: [{ $ref: "#/$defs/V" }] },
    one: { oneOf: [{ const: "a" }, { const: "b" }] },
    nested: { type: "array", items: { type: "array", items: { type: "number" } } },
    hex: { type: "string", contentEncoding: "hex" },
    noitems: { type: "array" },
    inner: { type: "object", properties: { deep: { type: ["number", "null"] } } },
  },
};
const bad = {
  "bad-schema": [
    { topic: "/bad", schema: { name: "hilrig.Bad", text: JSON.stringify(badSchema) }, message: () => ({}) },
    { topic: "/notobject", schema: { name: "hilrig.Num", text: JSON.stringify({ type: "number" }) }, message: () => 1 },
  ],
  "bad-wellknown": [
    // the package's schema, indented by 4: same JSON, other text
    { topic: "/tf", schema: { name: "foxglove.FrameTransforms", text: JSON.stringify(fox.FrameTransforms, null, 4) }, message: tf },
    // the embedded schema is lax (just an object), the message misses what the package requires
    { topic: "/scene", schema: { name: "foxglove.SceneUpdate", text: JSON.stringify({ type: "object" }) }, message: () => ({ entities: [] }) },
    { topic: "/x", schema: { name: "foxglove.NoSuchSchema", text: JSON.stringify({ type: "object" }) }, message: () => ({}) },
  ],
  "bad-messages": [
    { topic: "/timing", schema: { name: "hilrig.Timing", text: JSON.stringify({ type: "object", properties: { ns: { type: "integer", minimum: 0 } }, required: ["ns"] }) },
      message: (k) => `{"ns":${1797059628539574752n + BigInt(k)}}` },
    { topic: "/state", schema: { name: "hilrig.S", text: JSON.stringify({ type: "object", properties: { t: { type: "number" } }, required: ["t"], additionalProperties: false }) },
      message: (k) => (k % 2 ? { t: k } : { t: "late", extra: 1 }) },
    { topic: "/garbage", schema: { name: "hilrig.G", text: JSON.stringify({ type: "object" }) }, message: (k) => (k === 3 ? "{not json" : {}) },
  ],
};
bad["bad-ros1"] = [
  // one message a byte too long: the definition does not consume it
  { topic: "/long", encoding: "ros1", schema: { name: "hilrig/S", text: rawDefinition }, message: (k) => rawState(k, k === 7 ? 1 : 0) },
  // a field more than the bytes hold
  { topic: "/short", encoding: "ros1", schema: { name: "hilrig/S2", text: `${rawDefinition}uint32 extra\n` }, message: (k) => rawState(k) },
  { topic: "/unparsed", encoding: "ros1", schema: { name: "hilrig/S3", text: "float64[2 q\n" }, message: (k) => rawState(k) },
  { topic: "/jsonschema", encoding: "ros1", schema: { name: "hilrig/S4", encoding: "jsonschema", text: "{}" }, message: (k) => rawState(k) },
];
const expected = {
  good: [],
  "bad-ros1": [
    "[ros1] /long (channel 0): 1 of 50 messages do not decode with schema hilrig/S, first (log time 0.070 s): the definition reads 26 of the message's 27 bytes",
    "[ros1] /short (channel 1): 50 of 50 messages do not decode with schema hilrig/S2",
    "[ros1] /unparsed (channel 2): schema hilrig/S3 does not parse as ros1msg: Syntax error",
    "[ros1] /jsonschema (channel 3): message encoding ros1 needs schema encoding ros1msg, not jsonschema",
  ],
  "bad-schema": [
    'Unsupported type ["integer","null"] for list', "Unsupported type undefined for none", 'Unsupported type "null" for nul',
    "Unsupported type undefined for ref", "Unsupported type undefined for any", 'all: "allOf" is ignored',
    "Unsupported type for one: oneOf alternatives must have number values", 'Unsupported type "array" for array item nested',
    'Unsupported contentEncoding "hex" in hex', "for array noitems", 'Unsupported type ["number","null"] for inner.deep',
    'Expected "type": "object" for schema hilrig.Num, got "number"',
  ],
  "bad-wellknown": [
    "[foxglove.FrameTransforms] /tf (channel 0): the embedded schema text is not @foxglove/schemas", "(same JSON, other formatting)",
    "[foxglove.SceneUpdate] /scene (channel 1): the embedded schema text", "[foxglove.SceneUpdate] /scene (channel 1): 50 of 50 messages fail the @foxglove/schemas",
    "foxglove.NoSuchSchema is not a schema of @foxglove/schemas",
  ],
  "bad-messages": [
    "[big integer] /timing (channel 0): 50 integers beyond 2^53 - 1 in 50 of 50 messages (fields ns)",
    "[schema] /state (channel 1): 25 of 50 messages fail schema hilrig.S", "[json] /garbage (channel 2): 1 messages are not JSON",
  ],
};
const knownBad = ["Chunks without message indexes are not currently supported", "[empty chunk]", "Unsupported type [", "[big integer]"];

function run(file) {
  try {
    return { code: 0, out: execFileSync(process.execPath, [join(HERE, "check-recordings.mjs"), file], { encoding: "utf8" }) };
  } catch (e) {
    return { code: e.status, out: `${e.stdout}${e.stderr}` };
  }
}
let failed = 0;
const expect = (name, file, wantCode, substrings) => {
  const { code, out } = run(file);
  const missing = substrings.filter((s) => !out.includes(s));
  const ok = code === wantCode && missing.length === 0;
  if (!ok) failed++;
  console.log(`selftest: ${ok ? "ok  " : "FAIL"} ${name}: exit ${code} (want ${wantCode})${missing.length ? `; missing: ${missing.join(" | ")}` : ""}`);
  if (!ok || process.env.SELFTEST_VERBOSE) console.log(out.replace(/^/gm, "    "));
};
expect("good", await writeMcap(join(dir, "good.mcap"), good()), 0, ["0 problems"]);
for (const [name, chans] of Object.entries(bad)) expect(name, await writeMcap(join(dir, `${name}.mcap`), chans), 1, expected[name]);
for (const f of args) expect(`known-bad ${f}`, f, 1, knownBad);
if (!keep) rmSync(dir, { recursive: true, force: true });
console.log(`selftest: ${failed ? `${failed} FAILED` : "all ok"}`);
process.exit(failed ? 1 : 0);
