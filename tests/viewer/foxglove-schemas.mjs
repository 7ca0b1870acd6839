// The Foxglove well-known JSON schemas hilrig vendors into recording/schemas/foxglove/, taken from
// the pinned npm package @foxglove/schemas. The package ships them as JavaScript objects (its
// "jsonschema" entry point, dist/jsonschema/index.js), not as .json files; written with
// JSON.stringify(schema, null, 2) plus a newline they are byte for byte the schemas/jsonschema/*.json
// files of the package's source (github.com/foxglove/foxglove-sdk at tag typescript/schemas/v<version>).
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const require = createRequire(import.meta.url);
const HERE = dirname(fileURLToPath(import.meta.url));
export const PACKAGE = "@foxglove/schemas";
export const VERSION = JSON.parse(readFileSync(join(HERE, "node_modules", PACKAGE, "package.json"), "utf8")).version;
export const DIR = join(HERE, "..", "..", "recording", "schemas", "foxglove");
// the schemas the recorder writes; whatever they reference is added below (today: nothing, each
// package schema has its nested types inline and no "$ref")
export const NAMES = ["FrameTransforms", "FrameTransform", "SceneUpdate", "Log"];

const schemas = require(`${PACKAGE}/jsonschema`);

/** Map file name -> exact file text, for NAMES and every schema they "$ref" (by title). */
export function expectedFiles() {
  const files = new Map();
  const byTitle = new Map(Object.entries(schemas).map(([k, s]) => [s.title, k]));
  const todo = [...NAMES];
  while (todo.length) {
    const name = todo.shift();
    if (files.has(`${name}.json`)) continue;
    const schema = schemas[name];
    if (!schema || schema.title !== `foxglove.${name}`) throw new Error(`${PACKAGE} ${VERSION} has no schema foxglove.${name}`);
    files.set(`${name}.json`, `${JSON.stringify(schema, null, 2)}\n`);
    for (const [, ref] of JSON.stringify(schema).matchAll(/"\$ref":"([^"]+)"/g)) {
      const t = ref.replace(/^.*[#/]/, "");
      const k = byTitle.get(t) ?? byTitle.get(`foxglove.${t}`) ?? t;
      if (!schemas[k]) throw new Error(`foxglove.${name} references ${ref}, which ${PACKAGE} does not export`);
      todo.push(k);
    }
  }
  return files;
}
