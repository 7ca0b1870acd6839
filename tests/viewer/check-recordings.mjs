#!/usr/bin/env node
// Does each hilrig recording open in Foxglove-compatible viewers (Foxglove, Lichtblick)?
//   node check-recordings.mjs FILE.mcap...
// Per file: one "FILE: PROBLEM [layer] ..." line per problem ("note" lines do not count), then
// "FILE: N problems (...)"; at the end "check-recordings: N problems in M files".
// Exit status: 0 when no file has a problem, 1 otherwise, 2 on a usage error.
//
// Layers:
//  [@mcap/core V indexed|stream]  each @mcap/core version (2.0.2: Lichtblick 1.10's and the last
//      open-source Foxglove Studio's; and the current one) reads the file with McapIndexedReader
//      (all messages with chunk CRCs validated, reverse, per-topic and all-topic filtered reads)
//      and McapStreamReader (chunk CRCs validated); counts must agree between readers and with
//      the Statistics record.
//  [empty chunk]   a chunk that holds no messages (@mcap/core < 2.1.7 cannot read the file).
//  [viewer schema] the viewer's parseJsonSchema rules (see viewer-json-schema.mjs): a channel
//      whose schema breaks them is dropped by the viewer; plus "$ref"/"anyOf"/"allOf"/non-enum
//      "oneOf", which the viewer ignores.
//  [schema]        every message of every json channel against its own JSON schema (ajv; the
//      draft its "$schema" names, draft-07 when it names none).
//  [big integer]   integers beyond 2^53 - 1 in JSON messages: JSON.parse in the viewer rounds them.
//  [ros1]          ros1 channels (format 3's raw samples, schema encoding ros1msg), decoded as
//      Foxglove and Lichtblick do: the definition parsed by @foxglove/rosmsg, every message read by
//      @foxglove/rosmsg-serialization's MessageReader; it must consume the message's bytes
//      exactly and yield the definition's fields (constants excepted), in its order.
//  [foxglove.NAME] channels whose schema is a Foxglove well-known schema: the embedded schema text
//      must equal the one of the pinned @foxglove/schemas, as published (JSON.stringify(schema,
//      null, 2), a trailing newline allowed) or compact (JSON.stringify(schema), what the recorder
//      writes), and every message must validate against the package's schema.
import { createReadStream, readFileSync } from "node:fs";
import { open } from "node:fs/promises";
import { createRequire } from "node:module";
import { basename, dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

import { bigIntegers, compile, fmtErrors, takeAjvWarnings } from "./json-checks.mjs";
import { strictSchemaErrors, viewerSchemaErrors } from "./viewer-json-schema.mjs";

const require = createRequire(import.meta.url);
const HERE = dirname(fileURLToPath(import.meta.url));
// read from node_modules directly: @mcap/core's "exports" hide its package.json
const pkgVersion = (name) => JSON.parse(readFileSync(join(HERE, "node_modules", name, "package.json"), "utf8")).version;
const { loadDecompressHandlers } = require("@mcap/support");
const foxgloveSchemas = require("@foxglove/schemas/jsonschema");
const { parse: parseRosmsg } = require("@foxglove/rosmsg");
const { MessageReader, StandardTypeReader } = require("@foxglove/rosmsg-serialization");

const LIBS = [
  { pkg: "mcap-core-2.0.2", what: "Lichtblick 1.10's, the last open-source Foxglove Studio's" },
  { pkg: "@mcap/core", what: "current" },
].map((l) => {
  const version = pkgVersion(l.pkg);
  return { ...l, version, label: `@mcap/core ${version}`, lib: require(l.pkg) };
});
const decompressHandlers = await loadDecompressHandlers(); // zstd, lz4, bz2 (wasm), as viewer-check does
const td = new TextDecoder();
const sec = (ns) => (Number(ns) / 1e9).toFixed(3);

// ---- one file ----------------------------------------------------------------------------------
async function checkFile(file) {
  const problems = []; // [layer, message]
  const notes = [];
  const fh = await open(file, "r");
  const size = (await fh.stat()).size;
  const readable = {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      const { bytesRead } = await fh.read(buf, 0, buf.length, Number(offset));
      if (bytesRead !== buf.length) throw new Error(`short read at ${offset}`);
      return buf;
    },
  };
  const results = [];
  try {
    for (const l of LIBS) {
      const stream = await streamRead(l, file, problems, l === LIBS.at(-1)); // the current one feeds the checks
      const indexed = await indexedRead(l, readable, problems);
      results.push({ l, stream, indexed });
      if (stream.ok && indexed?.counts) {
        const ids = new Set([...stream.counts.keys(), ...indexed.counts.keys()]);
        for (const id of ids) {
          const [s, i] = [stream.counts.get(id) ?? 0, indexed.counts.get(id) ?? 0];
          if (s !== i)
            problems.push([
              `${l.label}`,
              `channel ${id} (${stream.channels.get(id)?.topic}): the stream reader yields ${s} messages, the indexed reader ${i}`,
            ]);
        }
      }
    }
  } finally {
    await fh.close();
  }
  // empty chunks, from the current version's stream read, located with the chunk indexes
  const cur = results.at(-1);
  const chunkIndexes = [...(cur.indexed?.r.chunkIndexes ?? [])].sort((a, b) =>
    a.chunkStartOffset < b.chunkStartOffset ? -1 : 1,
  );
  const nChunks = cur.stream.chunkMessages.length;
  cur.stream.chunkMessages.forEach((n, i) => {
    if (n !== 0) return;
    const ci = chunkIndexes.length === nChunks ? chunkIndexes[i] : undefined;
    const where = ci ? ` at offset ${ci.chunkStartOffset}` : "";
    problems.push([
      "empty chunk",
      `chunk ${i + 1} of ${nChunks}${where} holds no messages: @mcap/core < 2.1.7 (Lichtblick 1.10, older Foxglove) fails on it with "Chunks without message indexes are not currently supported"`,
    ]);
  });
  for (const ci of chunkIndexes)
    if (ci.messageIndexOffsets.size === 0 && chunkIndexes.length !== nChunks)
      problems.push(["empty chunk", `the chunk at offset ${ci.chunkStartOffset} has no message indexes (no messages)`]);

  // statistics against what the readers saw
  const st = cur.indexed?.r.statistics;
  if (cur.indexed && !st) notes.push(["statistics", "no Statistics record: message counts not cross-checked"]);
  for (const { l, stream, indexed } of results) {
    if (!st || !indexed) continue;
    for (const [what, counts, ok] of [
      ["indexed", indexed.counts, !!indexed.counts],
      ["stream", stream.counts, stream.ok],
    ]) {
      if (!ok) continue;
      const total = [...counts.values()].reduce((a, b) => a + b, 0);
      if (BigInt(total) !== st.messageCount)
        problems.push([`${l.label} ${what}`, `the Statistics record says ${st.messageCount} messages, the reader yields ${total}`]);
      for (const [id, want] of st.channelMessageCounts)
        if (BigInt(counts.get(id) ?? 0) !== want)
          problems.push([
            `${l.label} ${what}`,
            `channel ${id}: the Statistics record says ${want} messages, the reader yields ${counts.get(id) ?? 0}`,
          ]);
    }
  }

  // channel and message checks, fed by the current version's stream read
  for (const [id, ch] of cur.stream.channels) {
    const label = `${ch.topic} (channel ${id})`;
    const schemaName = ch.schema?.name;
    for (const e of ch.viewerErrors)
      problems.push(["viewer schema", `Error in topic ${ch.topic} (channel ${id}): ${e} (the viewer drops this channel)`]);
    for (const e of ch.strictErrors) problems.push(["viewer schema", `${label}, schema ${schemaName}: ${e}`]);
    for (const [layer, msg] of ch.setupProblems) problems.push([layer, msg]);
    if (ch.encoding === "json" && !ch.schema) notes.push(["schema", `${label} has no schema: its messages are not validated`]);
    if (ch.encoding !== "json" && ch.encoding !== "ros1")
      notes.push(["schema", `${label}: message encoding ${ch.encoding} is not checked here`]);
    if (ch.ros1 && ch.ros1.bad)
      problems.push([
        "ros1",
        `${label}: ${ch.ros1.bad.n} of ${ch.n} messages do not decode with schema ${schemaName}, first (log time ${ch.ros1.bad.at} s): ${ch.ros1.bad.first}`,
      ]);
    if (ch.ros1 && !ch.ros1.bad && ch.n)
      notes.push(["ros1", `${label}: ${ch.n} messages of ${ch.ros1.size} bytes decoded with ${ch.ros1.fields.length} fields of ${schemaName}`]);
    if (ch.notJson) problems.push(["json", `${label}: ${ch.notJson.n} messages are not JSON, first: ${ch.notJson.first}`]);
    if (ch.invalid)
      problems.push([
        "schema",
        `${label}: ${ch.invalid.n} of ${ch.n} messages fail schema ${schemaName}, first (log time ${ch.invalid.at} s): ${ch.invalid.first}`,
      ]);
    if (ch.wkInvalid)
      problems.push([
        schemaName,
        `${label}: ${ch.wkInvalid.n} of ${ch.n} messages fail the @foxglove/schemas ${pkgVersion("@foxglove/schemas")} schema, first (log time ${ch.wkInvalid.at} s): ${ch.wkInvalid.first}`,
      ]);
    if (ch.big.n) {
      const rounded = ch.big.rounded ? `, ${ch.big.rounded} of them rounded, e.g. ${ch.big.example}` : "";
      problems.push([
        "big integer",
        `${label}: ${ch.big.n} integers beyond 2^53 - 1 in ${ch.big.msgs} of ${ch.n} messages (fields ${[...ch.big.keys].join(", ")}): JSON.parse in the viewer loses their exact value${rounded}`,
      ]);
    }
  }
  for (const w of takeAjvWarnings()) notes.push(["ajv", w]);

  const chans = cur.stream.channels.size;
  const msgs = cur.stream.n;
  return { problems, notes, summary: `${chans} channels, ${msgs} messages, ${nChunks} chunks; read with ${LIBS.map((l) => l.label).join(" and ")}` };
}

// ---- McapStreamReader --------------------------------------------------------------------------
async function streamRead(l, file, problems, feed) {
  const layer = `${l.label} stream`;
  const sr = new l.lib.McapStreamReader({ decompressHandlers, validateCrcs: true, includeChunks: true });
  const counts = new Map();
  const schemas = new Map();
  const channels = new Map();
  const chunkMessages = []; // messages per chunk, in file order
  let inChunk = false;
  let n = 0;
  let ok = true;
  try {
    for await (const piece of createReadStream(file, { highWaterMark: 1 << 20 })) {
      sr.append(piece);
      for (let rec; (rec = sr.nextRecord()); ) {
        switch (rec.type) {
          case "Chunk":
            chunkMessages.push(0);
            inChunk = true;
            break;
          case "Schema":
            if (!schemas.has(rec.id)) schemas.set(rec.id, rec);
            break;
          case "Channel":
            if (!channels.has(rec.id)) channels.set(rec.id, feed ? newChannel(rec, schemas) : { topic: rec.topic });
            break;
          case "Message":
            n++;
            counts.set(rec.channelId, (counts.get(rec.channelId) ?? 0) + 1);
            if (inChunk) chunkMessages[chunkMessages.length - 1]++;
            if (feed) onMessage(channels.get(rec.channelId), rec);
            break;
          default:
            inChunk = false; // records inside a chunk are only Schema, Channel and Message
        }
      }
    }
    if (!sr.done()) {
      ok = false;
      problems.push([layer, `the file ends before its footer (${sr.bytesRemaining()} bytes left): truncated?`]);
    }
  } catch (e) {
    ok = false;
    problems.push([layer, `${e.message} (after ${n} messages)`]);
  }
  return { ok, counts, channels, chunkMessages, n };
}

// ---- McapIndexedReader: the reads a viewer's player makes ---------------------------------------
async function indexedRead(l, readable, problems) {
  const layer = `${l.label} indexed`;
  let r;
  try {
    r = await l.lib.McapIndexedReader.Initialize({ readable, decompressHandlers });
  } catch (e) {
    problems.push([layer, `Initialize: ${e.message} (the viewer falls back to reading the whole file)`]);
    return undefined;
  }
  const failures = new Map(); // message -> reads
  const attempt = async (what, fn) => {
    try {
      await fn();
      return true;
    } catch (e) {
      const reads = failures.get(e.message) ?? [];
      if (!reads.includes(what)) reads.push(what);
      failures.set(e.message, reads);
      return false;
    }
  };
  const counts = new Map();
  const allOk = await attempt("all messages", async () => {
    for await (const m of r.readMessages({ validateCrcs: true }))
      counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
  });
  const total = [...counts.values()].reduce((a, b) => a + b, 0);
  let reverse = 0;
  let last;
  let outOfOrder = 0;
  const revOk = await attempt("reverse", async () => {
    for await (const m of r.readMessages({ reverse: true, validateCrcs: true })) {
      reverse++;
      if (last !== undefined && m.logTime > last) outOfOrder++;
      last = m.logTime;
    }
  });
  if (allOk && revOk && reverse !== total)
    problems.push([layer, `the reverse read yields ${reverse} messages, the forward read ${total}`]);
  if (outOfOrder) problems.push([layer, `the reverse read yields ${outOfOrder} messages out of log-time order`]);
  const byTopic = new Map();
  for (const [id, c] of r.channelsById) byTopic.set(c.topic, [...(byTopic.get(c.topic) ?? []), id]);
  for (const [topic, ids] of byTopic) {
    let got = 0;
    const ok = await attempt("topic-filtered", async () => {
      for await (const _ of r.readMessages({ topics: [topic], validateCrcs: true })) got++;
    });
    const want = ids.reduce((a, id) => a + (counts.get(id) ?? 0), 0);
    if (ok && allOk && got !== want)
      problems.push([layer, `${topic}: the topic-filtered read yields ${got} messages, the full read ${want}`]);
  }
  let all = 0;
  const allTopicsOk = await attempt("all-topics filtered", async () => {
    for await (const _ of r.readMessages({ topics: [...byTopic.keys()] })) all++;
  });
  if (allTopicsOk && allOk && all !== total)
    problems.push([layer, `the read filtered on all topics yields ${all} messages, the full read ${total}`]);
  for (const [msg, reads] of failures) problems.push([layer, `${msg} (${reads.join(", ")} reads)`]);
  return { r, counts: allOk ? counts : undefined };
}

// ---- channels and messages ---------------------------------------------------------------------
function newChannel(c, schemas) {
  const schema = c.schemaId === 0 ? undefined : schemas.get(c.schemaId);
  const ch = {
    topic: c.topic,
    encoding: c.messageEncoding,
    schema,
    n: 0,
    viewerErrors: [],
    strictErrors: [],
    setupProblems: [],
    big: { n: 0, msgs: 0, rounded: 0, keys: new Set() },
  };
  const label = `${c.topic} (channel ${c.id})`;
  if (c.schemaId !== 0 && !schema) {
    ch.setupProblems.push(["viewer schema", `${label}: schema id ${c.schemaId} is not defined before the channel`]);
    return ch;
  }
  if (c.messageEncoding === "ros1") {
    ch.ros1 = ros1Reader(schema, label, ch.setupProblems);
    return ch;
  }
  if (c.messageEncoding !== "json") return ch;
  ch.viewerErrors = viewerSchemaErrors(schema, c.messageEncoding);
  ch.strictErrors = strictSchemaErrors(schema);
  if (schema?.encoding === "jsonschema" && schema.data.length > 0) {
    let parsed;
    try {
      parsed = JSON.parse(td.decode(schema.data));
    } catch {
      /* a viewer error already */
    }
    if (parsed && typeof parsed === "object") ch.validate = compile(parsed, `${label}, schema ${schema.name}`, ch.setupProblems);
  }
  // Foxglove well-known schemas: the package's schema, and the embedded text must be the package's
  if (schema?.name?.startsWith("foxglove.")) {
    const short = schema.name.slice("foxglove.".length);
    const pkg = Object.hasOwn(foxgloveSchemas, short) ? foxgloveSchemas[short] : undefined;
    const fv = `@foxglove/schemas ${pkgVersion("@foxglove/schemas")}`;
    if (!pkg || pkg.title !== schema.name) {
      ch.setupProblems.push([schema.name, `${label}: ${schema.name} is not a schema of ${fv}: the viewer's panels will not recognise it`]);
    } else {
      const canonical = JSON.stringify(pkg, null, 2);
      const text = td.decode(schema.data);
      if (schema.encoding !== "jsonschema")
        ch.setupProblems.push([schema.name, `${label}: schema encoding ${schema.encoding}, not jsonschema; the text is not compared`]);
      else if (text !== canonical && text !== `${canonical}\n` && text !== JSON.stringify(pkg)) {
        let same = false;
        try {
          same = JSON.stringify(JSON.parse(text)) === JSON.stringify(pkg);
        } catch {
          /* not JSON */
        }
        ch.setupProblems.push([
          schema.name,
          `${label}: the embedded schema text is not ${fv}'s (JSON.stringify(schema, null, 2) or JSON.stringify(schema))${same ? " (same JSON, other formatting)" : ""}`,
        ]);
      }
      ch.wkValidate = compile(pkg, `${label}, ${fv} ${schema.name}`, ch.setupProblems);
    }
  }
  return ch;
}

// A ros1 channel's reader, as the viewers' parseChannel makes it: parse(definition, { ros2: false })
// and MessageReader over the parsed definitions.
function ros1Reader(schema, label, setupProblems) {
  if (schema?.encoding !== "ros1msg") {
    setupProblems.push(["ros1", `${label}: message encoding ros1 needs schema encoding ros1msg, not ${schema?.encoding ?? "no schema"}`]);
    return undefined;
  }
  try {
    const definitions = parseRosmsg(td.decode(schema.data), { ros2: false });
    const fields = definitions[0].definitions.filter((f) => !f.isConstant).map((f) => f.name);
    return { reader: new MessageReader(definitions), fields, size: undefined };
  } catch (e) {
    setupProblems.push(["ros1", `${label}: schema ${schema.name} does not parse as ros1msg: ${e.message.split("\n")[0]} (the viewer drops this channel)`]);
    return undefined;
  }
}

// One ros1 message: read with the definition's reader, its bytes consumed exactly, its fields the
// definition's. Returns what is wrong, or undefined.
function ros1Fault(r, data) {
  const std = new StandardTypeReader(data);
  let msg;
  try {
    msg = new r.reader.reader(std); // what MessageReader.readMessage does, keeping the reader's offset
  } catch (e) {
    return `${e.message} (${data.byteLength} bytes)`;
  }
  if (std.offset !== data.byteLength) return `the definition reads ${std.offset} of the message's ${data.byteLength} bytes`;
  const keys = Object.keys(msg);
  if (keys.join(",") !== r.fields.join(",")) return `decoded fields ${keys.join(", ")}, the definition's are ${r.fields.join(", ")}`;
  const again = r.reader.readMessage(data); // the public API gives the same message
  if (Object.keys(again).join(",") !== keys.join(",")) return "MessageReader.readMessage yields other fields";
  r.size ??= data.byteLength;
  return undefined;
}

function onMessage(ch, m) {
  if (!ch) return;
  ch.n++;
  if (ch.ros1) {
    const fault = ros1Fault(ch.ros1, m.data);
    if (fault) {
      ch.ros1.bad ??= { n: 0, at: sec(m.logTime), first: fault };
      ch.ros1.bad.n++;
    }
    return;
  }
  if (ch.encoding !== "json") return;
  const text = td.decode(m.data);
  let value;
  try {
    value = JSON.parse(text);
  } catch (e) {
    ch.notJson ??= { n: 0, first: `${e.message} (log time ${sec(m.logTime)} s)` };
    ch.notJson.n++;
    return;
  }
  if (ch.validate && !ch.validate(value)) {
    ch.invalid ??= { n: 0, at: sec(m.logTime), first: fmtErrors(ch.validate.errors) };
    ch.invalid.n++;
  }
  if (ch.wkValidate && !ch.wkValidate(value)) {
    ch.wkInvalid ??= { n: 0, at: sec(m.logTime), first: fmtErrors(ch.wkValidate.errors) };
    ch.wkInvalid.n++;
  }
  const big = bigIntegers(text);
  if (big.length) {
    ch.big.msgs++;
    for (const b of big) {
      ch.big.n++;
      if (ch.big.keys.size < 6) ch.big.keys.add(b.key);
      if (BigInt(Number(b.literal)) !== BigInt(b.literal)) {
        ch.big.rounded++;
        ch.big.example ??= `${b.key} ${b.literal} -> ${BigInt(Number(b.literal))}`;
      }
    }
  }
}

// ---- main --------------------------------------------------------------------------------------
const files = process.argv.slice(2);
if (files.length === 0 || files.some((f) => f === "-h" || f === "--help" || f.startsWith("-"))) {
  console.error(readFileSync(new URL(import.meta.url), "utf8").split("\n").slice(1, 6).map((s) => s.replace(/^\/\/ ?/, "")).join("\n"));
  process.exit(2);
}
let total = 0;
let bad = 0;
for (const file of files) {
  const name = basename(file);
  const t0 = Date.now();
  let res;
  try {
    res = await checkFile(file);
  } catch (e) {
    res = { problems: [["file", `cannot check ${file}: ${e.message}`]], notes: [], summary: "not read" };
  }
  for (const [layer, msg] of res.problems) console.log(`${name}: PROBLEM [${layer}] ${msg}`);
  for (const [layer, msg] of res.notes) console.log(`${name}: note [${layer}] ${msg}`);
  const n = res.problems.length;
  console.log(`${name}: ${n} problem${n === 1 ? "" : "s"} (${res.summary}; ${((Date.now() - t0) / 1000).toFixed(1)} s)`);
  total += n;
  if (n) bad++;
}
console.log(`check-recordings: ${total} problems in ${bad} of ${files.length} files`);
process.exit(total ? 1 : 0);
