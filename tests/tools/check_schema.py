"""Validates a JSON output of rbr against its JSON Schema (Draft 2020-12).

Usage: check_schema.py SCHEMA.json OUTPUT.json
Exit 0 when OUTPUT conforms; 1 listing every violation (path in the output, the message).
"""
import json
import sys

import jsonschema


def main():
    schema_path, output_path = sys.argv[1:3]
    with open(schema_path) as f:
        schema = json.load(f)
    with open(output_path) as f:
        output = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    errors = sorted(
        jsonschema.Draft202012Validator(schema).iter_errors(output),
        key=lambda e: list(map(str, e.absolute_path)),
    )
    for e in errors:
        path = "/".join(map(str, e.absolute_path)) or "(top level)"
        print(f"{output_path}: {path}: {e.message}")
    if errors:
        print(f"{len(errors)} violations of {schema_path}")
        return 1
    print(f"{output_path} conforms to {schema_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
