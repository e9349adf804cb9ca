#!/usr/bin/env python3
"""Validates reports against a JSON Schema with the `jsonschema` package:
`validate_reports.py SCHEMA.json REPORT.json...`. Prints one JSON line:
how many reports, how many violations, the first ones, and any top-level
key of a report that the schema does not describe."""

import json
import sys

from jsonschema import Draft202012Validator


def main() -> int:
    schema = json.load(open(sys.argv[1]))
    Draft202012Validator.check_schema(schema)
    v = Draft202012Validator(schema)
    errors, undescribed = [], []
    for f in sys.argv[2:]:
        r = json.load(open(f))
        for e in v.iter_errors(r):
            errors.append(f"{f}: {'/'.join(map(str, e.absolute_path))}: {e.message[:120]}")
        undescribed += [f"{f}: {k}" for k in r if k not in schema.get("properties", {})]
    print(json.dumps({"reports": len(sys.argv) - 2, "violations": len(errors),
                      "first": errors[:10], "undescribed": undescribed[:10]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
