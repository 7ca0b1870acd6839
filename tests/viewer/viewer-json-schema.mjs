// What a Foxglove-compatible viewer makes of a JSON schema, for hilrig's recording checks.
//
// viewerSchemaErrors() mirrors, rule for rule and message for message, the JSON branch of
// Lichtblick's parseChannel and its parseJsonSchema:
//   lichtblick-suite/lichtblick @ 66adecb99ca4 (v1.28.1):
//     packages/mcap-support/src/parseJsonSchema.ts   (identical but for the copyright year in
//     packages/mcap-support/src/parseChannel.ts       v1.10.8, 9554e1e429c2; the last open-source
//                                                      Foxglove Studio has the same code)
// Lichtblick stops at the first error and then drops the whole channel; this port goes on, so that
// every offending field is listed. It only checks: it builds no datatypes.
//
// strictSchemaErrors() adds what the viewer silently ignores (so the channel loads, but the
// viewer's idea of the message differs from the schema's): "$ref", "anyOf", "allOf", and any
// "oneOf" other than the numeric enum form the viewer understands (foxglove.Log's `level`).

const str = (v) => JSON.stringify(v); // as Lichtblick formats values in its messages

/**
 * The errors the viewer's parseChannel raises for a `json` channel with this schema record
 * (`undefined` when the channel has none), as Lichtblick words them. Empty: the channel loads.
 */
export function viewerSchemaErrors(schemaRecord, messageEncoding = "json") {
  if (messageEncoding !== "json" || schemaRecord == undefined) return [];
  if (schemaRecord.encoding !== "jsonschema") {
    return [
      `Message encoding ${messageEncoding} with schema encoding '${schemaRecord.encoding}' is not supported (expected jsonschema or no schema)`,
    ];
  }
  if (schemaRecord.data.length === 0) return []; // no schema: loads, untyped
  let schema;
  try {
    schema = JSON.parse(new TextDecoder().decode(schemaRecord.data));
  } catch (e) {
    return [`${e.name}: ${e.message}`];
  }
  if (schema == undefined) return [];
  if (typeof schema !== "object") return [`Invalid schema, expected JSON object, got ${typeof schema}`];
  const errors = [];
  addFieldsRecursive(schema, schemaRecord.name, [], errors);
  return errors;
}

// parseJsonSchema.ts: addFieldsRecursive, with `throw new Error(m)` turned into `errors.push(m)`
function addFieldsRecursive(schema, typeName, keyPath, errors) {
  if (schema === null) {
    errors.push(`TypeError: Cannot read properties of null (reading 'type')`);
    return;
  }
  if (schema.type !== "object") {
    errors.push(`Expected "type": "object" for schema ${typeName}, got ${str(schema.type)}`);
    return;
  }
  const properties = schema.properties ?? {};
  for (const [fieldName, fieldSchema] of Object.entries(properties)) {
    const path = keyPath.concat(fieldName).join(".");
    if (fieldSchema === null) {
      errors.push(`TypeError: Cannot read properties of null (reading 'oneOf') for ${path}`);
      continue;
    }
    if (Array.isArray(fieldSchema.oneOf)) {
      if (fieldSchema.oneOf.every((alternative) => typeof alternative?.const === "number")) continue;
      errors.push(`Unsupported type for ${path}: oneOf alternatives must have number values`);
      continue;
    }
    switch (fieldSchema.type) {
      case "boolean":
        break;
      case "string":
        if (fieldSchema.contentEncoding !== undefined && fieldSchema.contentEncoding !== "base64")
          errors.push(`Unsupported contentEncoding ${str(fieldSchema.contentEncoding)} in ${path}`);
        break;
      case "number":
      case "integer":
        break;
      case "object":
        addFieldsRecursive(fieldSchema, `${typeName}.${fieldName}`, keyPath.concat(fieldName), errors);
        break;
      case "array": {
        const itemSchema = fieldSchema.items;
        if (itemSchema == undefined) {
          errors.push(
            `TypeError: Cannot read properties of ${itemSchema === null ? "null" : "undefined"} (reading 'type') for array ${path} (no "items")`,
          );
          break;
        }
        switch (itemSchema.type) {
          case "boolean":
            break;
          case "string":
            if (itemSchema.contentEncoding != undefined)
              errors.push(`Unsupported contentEncoding ${str(itemSchema.contentEncoding)} for array item ${path}`);
            break;
          case "number":
          case "integer":
            break;
          case "object":
            addFieldsRecursive(itemSchema, `${typeName}.${fieldName}`, keyPath.concat(fieldName), errors);
            break;
          default:
            errors.push(`Unsupported type ${str(itemSchema.type)} for array item ${path}`);
        }
        break;
      }
      case "null":
      default:
        errors.push(`Unsupported type ${str(fieldSchema.type)} for ${path}`);
    }
  }
}

const isNumericEnum = (oneOf) => Array.isArray(oneOf) && oneOf.every((a) => typeof a?.const === "number");

/**
 * Constructs the viewer does not follow although it accepts the schema: "$ref", "anyOf", "allOf"
 * and a non-enum "oneOf", at the top level or on any field the viewer reads (through `properties`
 * and array `items`). Fields the viewer already rejects are not repeated here.
 */
export function strictSchemaErrors(schemaRecord) {
  if (schemaRecord?.encoding !== "jsonschema" || schemaRecord.data.length === 0) return [];
  let schema;
  try {
    schema = JSON.parse(new TextDecoder().decode(schemaRecord.data));
  } catch {
    return []; // reported by viewerSchemaErrors
  }
  const errors = [];
  const flag = (node, where) => {
    if (node === null || typeof node !== "object") return;
    for (const k of ["$ref", "anyOf", "allOf"])
      if (k in node) errors.push(`${where}: "${k}" is ignored by the viewer's parseJsonSchema, which reads only "type"`);
    if ("oneOf" in node && !isNumericEnum(node.oneOf))
      errors.push(`${where}: "oneOf" other than numeric "const" alternatives is not understood by the viewer`);
  };
  const walk = (node, where) => {
    if (node === null || typeof node !== "object") return;
    if (node.type !== "object") return;
    for (const [name, field] of Object.entries(node.properties ?? {})) {
      const path = where ? `${where}.${name}` : name;
      if (field === null || typeof field !== "object") continue;
      if (Array.isArray(field.oneOf) && isNumericEnum(field.oneOf)) {
        for (const k of ["$ref", "anyOf", "allOf"])
          if (k in field) errors.push(`${path}: "${k}" is ignored by the viewer's parseJsonSchema, which reads only "type"`);
        continue;
      }
      if (typeof field.type !== "string") continue; // rejected by the viewer: reported there
      flag(field, path);
      if (field.type === "object") walk(field, path);
      if (field.type === "array" && field.items && typeof field.items === "object") {
        if (typeof field.items.type !== "string") continue;
        flag(field.items, `${path}[]`);
        if (field.items.type === "object") walk(field.items, path);
      }
    }
  };
  if (schema && typeof schema === "object") {
    flag(schema, "(top level)");
    walk(schema, "");
  }
  return errors;
}
