#!/usr/bin/env node
// Self-test of check-recordings.mjs on MCAP files written here, at test time, with the npm
// @mcap/core writer (zstd chunks): a good recording (hilrig-like JSON channels plus
// foxglove.FrameTransforms, foxglove.SceneUpdate and foxglove.Log) that must pass, and bad ones
// that must fail with the expected problems. Optional arguments: recordings known to fail with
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
const bytes = (v) => te.encode(typeof v === "string" ? v : JSON.stringify(v));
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
    const schemaId = c.schema ? await w.registerSchema({ name: c.schema.name, encoding: "jsonschema", data: bytes(c.schema.text) }) : 0;
    ids.push(await w.registerChannel({ topic: c.topic, messageEncoding: "json", schemaId, metadata: new Map() }));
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

const good = () => [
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
const expected = {
  good: [],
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
