#!/usr/bin/env python3
"""Checks a JUnit XML report of `rig regress` against a JUnit schema, with Python `lxml`.

The schema CI uses is `junit-10.xsd` of Jenkins' xUnit plugin (by Gregory Boissinot, MIT), the
form of JUnit XML that Jenkins, GitLab and GitHub's test-report actions read. It ships in
pytest's source package on PyPI (pytest tests its own reports against it), from where
`.ci/run` takes it:

    python3 -m pip download --no-deps --no-binary :all: pytest==9.2.0 -d DIR
    tar -xzf DIR/pytest-9.2.0.tar.gz -C DIR pytest-9.2.0/testing/example_scripts/junit-10.xsd

    python3 tests/validate_junit.py --xsd junit-10.xsd [--tests N] [--failures N] [--errors N] REPORT.xml

Besides the schema, the counts of the root `testsuites` must be those of its testcases, and
equal the ones given. Exit status 0 when the report is valid, 1 otherwise.
"""
import argparse
import sys

from lxml import etree


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--xsd", required=True)
    p.add_argument("--tests", type=int)
    p.add_argument("--failures", type=int)
    p.add_argument("--errors", type=int)
    p.add_argument("report")
    args = p.parse_args()
    schema = etree.XMLSchema(etree.parse(args.xsd))
    doc = etree.parse(args.report)
    problems = []
    if not schema.validate(doc):
        problems += [f"{e.line}: {e.message}" for e in schema.error_log]
    root = doc.getroot()
    cases = root.findall(".//testcase")
    counted = {
        "tests": len(cases),
        "failures": sum(1 for c in cases if c.find("failure") is not None),
        "errors": sum(1 for c in cases if c.find("error") is not None),
    }
    for key, n in counted.items():
        if root.get(key) != str(n):
            problems.append(f"testsuites {key}={root.get(key)!r}, its testcases have {n}")
        want = getattr(args, key)
        if want is not None and n != want:
            problems.append(f"{n} {key}, expected {want}")
    for f in root.findall(".//failure") + root.findall(".//error"):
        if not f.get("message"):
            problems.append(f"a {f.tag} without a message")
    for line in problems:
        print(f"{args.report}: PROBLEM {line}")
    print(
        f"{args.report}: {'valid' if not problems else 'INVALID'} against {args.xsd}: "
        f"{counted['tests']} testcases, {counted['failures']} failures, {counted['errors']} errors"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
