#!/usr/bin/env node
// Writes the Foxglove well-known JSON schemas the recorder uses into recording/schemas/foxglove/,
// from the installed @foxglove/schemas (see foxglove-schemas.mjs), and removes stale *.json there.
//   npm ci --prefix tests/viewer && node tests/viewer/vendor-foxglove-schemas.mjs
// LICENSE and README.md in that folder are kept (the package ships no LICENSE file; see README.md).
import { readdirSync, rmSync, writeFileSync, mkdirSync } from "node:fs";
import { join, relative } from "node:path";

import { DIR, PACKAGE, VERSION, expectedFiles } from "./foxglove-schemas.mjs";

mkdirSync(DIR, { recursive: true });
const files = expectedFiles();
for (const f of readdirSync(DIR)) if (f.endsWith(".json") && !files.has(f)) rmSync(join(DIR, f));
for (const [f, text] of files) writeFileSync(join(DIR, f), text);
console.log(`vendor-foxglove-schemas: wrote ${[...files.keys()].join(", ")} from ${PACKAGE} ${VERSION} into ${relative(process.cwd(), DIR) || "."}`);
