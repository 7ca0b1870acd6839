#!/usr/bin/env node
// Do the vendored schemas in recording/schemas/foxglove/ equal what the installed @foxglove/schemas
// gives? Prints one line per difference; exit 0 when none, 1 otherwise.
//   node tests/viewer/check-vendored.mjs      (fix: node tests/viewer/vendor-foxglove-schemas.mjs)
import { existsSync, readFileSync, readdirSync } from "node:fs";
import { join } from "node:path";

import { DIR, PACKAGE, VERSION, expectedFiles } from "./foxglove-schemas.mjs";

const problems = [];
const files = expectedFiles();
const present = existsSync(DIR) ? readdirSync(DIR) : [];
for (const [f, text] of files) {
  if (!present.includes(f)) problems.push(`${f}: missing`);
  else if (readFileSync(join(DIR, f), "utf8") !== text) problems.push(`${f}: differs from ${PACKAGE} ${VERSION}'s schema`);
}
for (const f of present) if (f.endsWith(".json") && !files.has(f)) problems.push(`${f}: not a schema the recorder vendors`);
for (const f of ["LICENSE", "README.md"]) if (!present.includes(f)) problems.push(`${f}: missing`);
if (present.includes("README.md") && !readFileSync(join(DIR, "README.md"), "utf8").includes(`${PACKAGE}@${VERSION}`))
  problems.push(`README.md does not name ${PACKAGE}@${VERSION}, the installed version`);
for (const p of problems) console.log(`check-vendored: PROBLEM recording/schemas/foxglove/${p}`);
console.log(`check-vendored: ${problems.length} problems (${files.size} schemas from ${PACKAGE} ${VERSION}; fix with: node tests/viewer/vendor-foxglove-schemas.mjs)`);
process.exit(problems.length ? 1 : 0);
