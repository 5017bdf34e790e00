// rovmap's own files against their written schemas (schemas/*.schema.json,
// JSON Schema 2020-12, by ajv): a file names its schema in its `schema`
// field (`rovmap.labels/1`, `rovmap.map/1`, `rovmap.report/1`).
//   node tests/browser/file_schemas.mjs FILE.json...
// As a module: schemaProblems(value) -> [] when valid.
import { readFileSync, readdirSync } from "node:fs";
import Ajv2020 from "ajv/dist/2020.js";

const dir = new URL("../../schemas/", import.meta.url).pathname;
const ajv = new Ajv2020({ strict: false, allErrors: true });
const byTitle = new Map();
for (const name of readdirSync(dir).filter((n) => n.endsWith(".schema.json"))) {
  const schema = JSON.parse(readFileSync(`${dir}${name}`, "utf8"));
  ajv.addSchema(schema, name);
  byTitle.set(schema.title, name);
}

export function schemaProblems(value) {
  const name = byTitle.get(value?.schema);
  if (!name) return [`names no known schema (schema: ${JSON.stringify(value?.schema)}; known: ${[...byTitle.keys()].join(", ")})`];
  const validate = ajv.getSchema(name);
  return validate(value) ? [] : [`${value.schema}: ${ajv.errorsText(validate.errors)}`];
}

if (import.meta.url === `file://${process.argv[1]}`) {
  let failed = 0;
  for (const file of process.argv.slice(2)) {
    // NaN and infinities are written as null by serde_json, so the text is JSON.
    const problems = schemaProblems(JSON.parse(readFileSync(file, "utf8")));
    for (const p of problems) console.log(`FAIL ${file}: ${p}`);
    if (problems.length) failed++;
    else console.log(`ok ${file} validates against its schema`);
  }
  process.exit(failed ? 1 : 0);
}
