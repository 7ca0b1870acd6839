#!/usr/bin/env node
// Live-view test client for the Foxglove WebSocket protocol (what the rig's live view serves).
//   node live-client.mjs ws://127.0.0.1:8765 [--timeout S] [--min-channels N] [--linger S]
// Connects, waits for serverInfo and advertise, subscribes to every advertised channel, and decodes
// each message with the channel's advertised encoding and schema: json (JSON.parse, the viewer's
// parseJsonSchema rules, ajv against the advertised jsonschema, and for foxglove.* schemas against
// @foxglove/schemas too; integers beyond 2^53 - 1 are a problem) or protobuf (protobufjs, from the
// advertised FileDescriptorSet). Prints "TOPIC: N messages, schema NAME, ok" (or PROBLEM ...) per
// channel. Exit 0 only when every advertised channel, and at least --min-channels (default 1),
// delivered a valid message and none an invalid one before --timeout (default 15 s); after the last
// channel's first message it listens --linger more seconds (default 1). 1 otherwise, 2 usage.
//
// Subprotocol: the foxglove crate's server (0.30) and the Foxglove SDK accept only
// "foxglove.sdk.v1"; @foxglove/ws-protocol's FoxgloveClient has no option for it (its
// SUPPORTED_SUBPROTOCOL is "foxglove.websocket.v1") and leaves the handshake to the WebSocket it is
// given. So the `ws` WebSocket is created here offering "foxglove.sdk.v1" first and the old name
// second (the same protocol; older servers know only it). "foxglove.sdk.v1.1" is not offered: there
// advertisements reference a schema table this client does not read.
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";

import { bigIntegers, compile, fmtErrors } from "./json-checks.mjs";
import { viewerSchemaErrors } from "./viewer-json-schema.mjs";

const require = createRequire(import.meta.url);
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");
const foxgloveSchemas = require("@foxglove/schemas/jsonschema");

const SUBPROTOCOLS = ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];

function usage() {
  console.error(readFileSync(new URL(import.meta.url), "utf8").split("\n").slice(1, 12).map((s) => s.replace(/^\/\/ ?/, "")).join("\n"));
  process.exit(2);
}
const argv = process.argv.slice(2);
let url;
const opt = { timeout: 15, "min-channels": 1, linger: 1 };
for (let i = 0; i < argv.length; i++) {
  const a = argv[i];
  if (a.startsWith("--")) {
    const k = a.slice(2);
    const v = Number(argv[++i]);
    if (!(k in opt) || !Number.isFinite(v) || v < 0) usage();
    opt[k] = v;
  } else if (!url && /^wss?:\/\//.test(a)) url = a;
  else usage();
}
if (!url) usage();

const td = new TextDecoder();
const channels = new Map(); // channel id -> state
const bySub = new Map(); // subscription id -> channel id
let serverInfo;
let negotiated;
let finishing;
const t0 = Date.now();
const problems = []; // connection-level problems

function prepare(ch) {
  const st = { ch, n: 0, ok: 0, bad: 0, firstError: undefined, problems: [], decode: undefined };
  const label = `${ch.topic} (channel ${ch.id})`;
  const schemaEncoding = ch.schemaEncoding ?? (ch.encoding === "json" ? "jsonschema" : ch.encoding);
  try {
    if (ch.encoding === "json") {
      const record = ch.schema ? { name: ch.schemaName, encoding: schemaEncoding, data: new TextEncoder().encode(ch.schema) } : undefined;
      for (const e of viewerSchemaErrors(record, "json")) st.problems.push(`the viewer drops this channel: ${e}`);
      const setup = [];
      const validators = [];
      if (ch.schema) {
        const v = compile(JSON.parse(ch.schema), label, setup);
        if (v) validators.push(["its schema", v]);
      }
      if (ch.schemaName?.startsWith("foxglove.")) {
        const pkg = foxgloveSchemas[ch.schemaName.slice("foxglove.".length)];
        if (!pkg || pkg.title !== ch.schemaName) setup.push(["", `${ch.schemaName} is not a schema of @foxglove/schemas`]);
        else {
          const v = compile(pkg, `${label}, @foxglove/schemas ${ch.schemaName}`, setup);
          if (v) validators.push([`@foxglove/schemas ${ch.schemaName}`, v]);
        }
      }
      for (const [, m] of setup) st.problems.push(m);
      st.decode = (bytes) => {
        const text = td.decode(bytes);
        const value = JSON.parse(text);
        for (const [what, v] of validators) if (!v(value)) throw new Error(`fails ${what}: ${fmtErrors(v.errors)}`);
        const big = bigIntegers(text);
        if (big.length) throw new Error(`${big.length} integers beyond 2^53 - 1 (${big[0].key} ${big[0].literal}): JSON.parse rounds them`);
        return value;
      };
    } else if (ch.encoding === "protobuf") {
      if (schemaEncoding !== "protobuf") throw new Error(`schema encoding ${schemaEncoding}, expected protobuf`);
      const fds = descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, "base64"));
      const type = protobuf.Root.fromDescriptor(fds).lookupType(ch.schemaName);
      st.decode = (bytes) => {
        const msg = type.decode(bytes);
        const err = type.verify(msg);
        if (err) throw new Error(err);
        return type.toObject(msg, { longs: String });
      };
    } else {
      st.problems.push(`message encoding ${ch.encoding} is not decoded by this client`);
    }
  } catch (e) {
    st.problems.push(`cannot prepare a decoder: ${e.message}`);
  }
  return st;
}

const ws = new WebSocket(url, SUBPROTOCOLS);
const client = new FoxgloveClient({ ws });
const timer = setTimeout(() => finish("timeout"), opt.timeout * 1000);

client.on("open", () => {
  negotiated = ws.protocol;
});
client.on("error", (e) => problems.push(`error: ${e?.message ?? e}`));
client.on("close", (e) => {
  if (!finishing) {
    problems.push(`the server closed the connection (code ${e?.code}${e?.reason ? `, ${e.reason}` : ""})`);
    finish("closed");
  }
});
client.on("serverInfo", (info) => {
  serverInfo = info;
});
client.on("status", (s) => {
  if (s.level >= 2) problems.push(`server status (level ${s.level}): ${s.message}`);
});
client.on("advertise", (list) => {
  for (const ch of list) {
    if (channels.has(ch.id)) continue;
    const st = prepare(ch);
    channels.set(ch.id, st);
    bySub.set(client.subscribe(ch.id), ch.id);
  }
});
client.on("unadvertise", (ids) => {
  for (const id of ids) {
    const st = channels.get(id);
    if (st && st.ok === 0) st.problems.push("unadvertised before it delivered a message");
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const st = channels.get(bySub.get(subscriptionId));
  if (!st) return;
  st.n++;
  if (!st.decode) return;
  try {
    st.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    st.ok++;
  } catch (e) {
    st.bad++;
    st.firstError ??= e.message;
  }
  maybeDone();
});
ws.on("unexpected-response", (_req, res) => {
  problems.push(`the server refused the WebSocket upgrade: HTTP ${res.statusCode}`);
  finish("refused");
});
ws.on("error", () => finish("error")); // the client's "error" handler records it

let lingering;
function maybeDone() {
  if (lingering || !serverInfo) return;
  const all = [...channels.values()];
  if (all.length >= opt["min-channels"] && all.every((s) => s.ok > 0)) {
    lingering = setTimeout(() => finish("done"), opt.linger * 1000);
  }
}

function finish(why) {
  if (finishing) return;
  finishing = true;
  clearTimeout(timer);
  clearTimeout(lingering);
  const secs = ((Date.now() - t0) / 1000).toFixed(1);
  const name = serverInfo ? `server "${serverInfo.name}"` : "no serverInfo";
  console.log(`live-client: ${url}, subprotocol ${negotiated ?? "none"}, ${name}, ${channels.size} channels advertised`);
  if (!serverInfo && !problems.length) problems.push("no serverInfo before the timeout");
  let good = 0;
  for (const st of [...channels.values()].sort((a, b) => a.ch.topic.localeCompare(b.ch.topic))) {
    const why2 = [...st.problems];
    if (st.bad) why2.push(`${st.bad} of ${st.n} messages invalid, first: ${st.firstError}`);
    if (st.ok === 0 && !st.bad) why2.push(`no message within ${opt.timeout} s`);
    const verdict = why2.length ? `PROBLEM ${why2.join("; ")}` : "ok";
    if (!why2.length) good++;
    console.log(`${st.ch.topic}: ${st.n} messages, schema ${st.ch.schemaName || "(none)"}, ${st.ch.encoding}, ${verdict}`);
  }
  if (channels.size < opt["min-channels"])
    problems.push(`${channels.size} channels advertised, --min-channels ${opt["min-channels"]}`);
  for (const p of problems) console.log(`live-client: PROBLEM ${p}`);
  const ok = problems.length === 0 && good === channels.size && channels.size >= opt["min-channels"];
  console.log(`live-client: ${good} of ${channels.size} channels ok in ${secs} s (${why})${ok ? "" : ": FAILED"}`);
  try {
    client.close();
  } catch {
    /* already closed */
  }
  setTimeout(() => process.exit(ok ? 0 : 1), 50);
}
