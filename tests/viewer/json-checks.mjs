// JSON checks shared by check-recordings.mjs and live-client.mjs: ajv for the draft a schema
// declares, and integers a double cannot hold exactly.
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const Ajv07 = require("ajv").default;
const Ajv2019 = require("ajv/dist/2019").default;
const Ajv2020 = require("ajv/dist/2020").default;
const draft06 = require("ajv/dist/refs/json-schema-draft-06.json");
const MAX_SAFE = BigInt(Number.MAX_SAFE_INTEGER);

// ---- ajv, one instance per draft (no "$schema": draft-07, as the Foxglove schemas are read) ----
// schemars' numeric "format"s: integer ranges where a double can hold them, otherwise "is a number"
const int = (lo, hi) => ({ type: "number", validate: (x) => Number.isInteger(x) && x >= lo && x <= hi });
const numericFormats = {
  int8: int(-128, 127),
  int16: int(-32768, 32767),
  int32: int(-(2 ** 31), 2 ** 31 - 1),
  int64: { type: "number", validate: (x) => Number.isInteger(x) },
  int: { type: "number", validate: (x) => Number.isInteger(x) },
  uint8: int(0, 255),
  uint16: int(0, 65535),
  uint32: int(0, 2 ** 32 - 1),
  uint64: { type: "number", validate: (x) => Number.isInteger(x) && x >= 0 },
  uint: { type: "number", validate: (x) => Number.isInteger(x) && x >= 0 },
  float: { type: "number", validate: () => true },
  double: { type: "number", validate: () => true },
};
let ajvWarnings = [];
/** The warnings ajv logged (unknown keywords or formats) since the last call. */
export function takeAjvWarnings() {
  const w = [...new Set(ajvWarnings)];
  ajvWarnings = [];
  return w;
}
const logger = { log() {}, warn: (...a) => ajvWarnings.push(a.join(" ")), error: (...a) => ajvWarnings.push(a.join(" ")) };
const ajvOptions = {
  allErrors: true,
  strict: "log", // unknown keywords or formats: a note, not a crash
  strictTypes: false,
  allowUnionTypes: true,
  logger,
  formats: numericFormats,
};
const ajvs = new Map();
function ajvFor(schema) {
  const raw = typeof schema.$schema === "string" ? schema.$schema : "";
  const id = raw.replace(/^https?:\/\//, "").replace(/#$/, "");
  const draft =
    id === ""
      ? "draft-07"
      : id === "json-schema.org/draft/2020-12/schema"
        ? "2020-12"
        : id === "json-schema.org/draft/2019-09/schema"
          ? "2019-09"
          : id === "json-schema.org/draft-07/schema"
            ? "draft-07"
            : id === "json-schema.org/draft-06/schema"
              ? "draft-06"
              : undefined;
  if (!draft) return { draft: raw, ajv: undefined };
  if (!ajvs.has(draft)) {
    const Cls = draft === "2020-12" ? Ajv2020 : draft === "2019-09" ? Ajv2019 : Ajv07;
    const a = new Cls(ajvOptions);
    if (draft === "draft-06") a.addMetaSchema(draft06);
    ajvs.set(draft, a);
  }
  return { draft, ajv: ajvs.get(draft) };
}
export function compile(schema, label, problems) {
  const { draft, ajv } = ajvFor(schema);
  if (!ajv) {
    problems.push(["schema", `${label}: "$schema": ${JSON.stringify(draft)} is not a draft this check (ajv 8) knows`]);
    return undefined;
  }
  try {
    return ajv.compile(schema);
  } catch (e) {
    problems.push(["schema", `${label}: ajv (${draft}) cannot compile it: ${e.message}`]);
    return undefined;
  }
}
export const fmtErrors = (errors) =>
  (errors ?? [])
    .slice(0, 3)
    .map((e) => `${e.instancePath || "/"} ${e.message}${e.params?.additionalProperty ? ` '${e.params.additionalProperty}'` : ""}`)
    .join("; ");

// ---- big integers in JSON text -----------------------------------------------------------------
/** Integer literals beyond 2^53 - 1 in a JSON text (strings skipped), with the key they belong to. */
export function bigIntegers(text) {
  const found = [];
  const stripped = text.replace(/"(?:[^"\\]|\\.)*"/g, (s) => " ".repeat(s.length)); // keep offsets
  for (const m of stripped.matchAll(/(?<![\w.])-?\d{16,}(?![\w.eE])/g)) {
    const big = BigInt(m[0]);
    if (big <= MAX_SAFE && big >= -MAX_SAFE) continue;
    // the key of this value: the last "key": before it, at this nesting level or above
    const key = /"((?:[^"\\]|\\.)*)"\s*:\s*(?:\[[^\]{}]*)?$/.exec(text.slice(Math.max(0, m.index - 200), m.index))?.[1];
    found.push({ literal: m[0], key: key ?? "?" });
  }
  return found;
}
