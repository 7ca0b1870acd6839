#!/usr/bin/env python3
"""The size limits of the rig's code: no function over 100 lines, no file over 700, and at most
one public error type (a `#[derive(..., Error)]` `pub enum` or `pub struct`) per library crate.

Tests (`#[cfg(test)]` items, `tests/` folders) and build scripts are not counted, nor are a
crate's binaries (`src/main.rs`, `src/bin/`). Run from the repository's root; exit 1 and one
line per excess if a limit is broken, `--list N` to show the N longest functions and files
whatever the limits.
"""
import argparse
import pathlib
import re
import sys

MAX_FUNCTION = 100
MAX_FILE = 700
MAX_ERRORS = 1
SKIP_PARTS = {"target", "tests", "node_modules", ".git"}

FN = re.compile(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)")
CFG_TEST = re.compile(r"#\[cfg\(test\)\]")
# A derive naming `Error` (`thiserror::Error`, `Error`), the attributes after it, then the item.
ERROR_TYPE = re.compile(
    r"#\[derive\(([^)]*)\)\]\s*(?:#\[[^\]]*\]\s*)*pub\s+(?:enum|struct)\s+([A-Za-z_][A-Za-z0-9_]*)"
)


def blank_literals(text):
    """The source with comments, strings and char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif (m := re.match(r'b?r(#*)"', text[i:i + 260])) and (i == 0 or not text[i - 1].isalnum()):
            end = '"' + m.group(1)
            j = text.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "'" and (m := re.match(r"'(\\.[^']*|[^\\'])'", text[i:i + 12])):
            out.append(" " * m.end())
            i += m.end()
        else:
            out.append(c)
            i += 1
    return "".join(out)


def matching_brace(code, start):
    """The index just after the brace that closes the one at `start`."""
    depth = 0
    for j in range(start, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j + 1
    return len(code)


def measure(path):
    """(lines outside tests, [(function, lines, first line)], [public error types]) of one file."""
    code = blank_literals(path.read_text())
    test_spans = []
    for m in CFG_TEST.finditer(code):
        brace, semi = code.find("{", m.end()), code.find(";", m.end())
        if brace < 0 or (0 <= semi < brace):
            continue
        test_spans.append((m.start(), matching_brace(code, brace)))
    in_tests = lambda pos: any(a <= pos < b for a, b in test_spans)
    test_lines = sum(code.count("\n", a, b) + 1 for a, b in test_spans)
    functions = []
    for m in FN.finditer(code):
        if in_tests(m.start()):
            continue
        brace, semi = code.find("{", m.end()), code.find(";", m.end())
        if brace < 0 or (0 <= semi < brace):
            continue  # a declaration without a body
        end = matching_brace(code, brace)
        first = code.count("\n", 0, m.start()) + 1
        functions.append((m.group(1), code.count("\n", m.start(), end) + 1, first))
    errors = [
        m.group(2)
        for m in ERROR_TYPE.finditer(code)
        if re.search(r"\bError\b", m.group(1)) and not in_tests(m.start())
    ]
    return code.count("\n") + 1 - test_lines, functions, errors


def library_crate(rel):
    """The folder of the library crate whose code `rel` is, or None (a binary, no crate)."""
    parts = rel.parts
    if "src" not in parts:
        return None
    src = parts.index("src")
    inside = parts[src + 1:]
    if inside[:1] == ("bin",) or inside == ("main.rs",):
        return None
    crate = pathlib.Path(*parts[:src])
    return str(crate) if (crate / "src" / "lib.rs").is_file() else None


def sources(root):
    for path in sorted(root.rglob("*.rs")):
        rel = path.relative_to(root)
        if SKIP_PARTS & set(rel.parts[:-1]) or path.name == "build.rs":
            continue
        yield rel, path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", type=int, metavar="N", help="show the N longest of each")
    args = parser.parse_args()
    root = pathlib.Path(".")
    files, functions, errors = [], [], {}
    for rel, path in sources(root):
        lines, fns, errs = measure(path)
        files.append((lines, str(rel)))
        functions += [(n, f"{rel}:{first} {name}") for name, n, first in fns]
        if errs and (crate := library_crate(rel)):
            errors.setdefault(crate, []).extend(errs)
    files.sort(reverse=True)
    functions.sort(reverse=True)
    if args.list:
        for n, where in functions[: args.list]:
            print(f"{n:5} {where}")
        print()
        for n, where in files[: args.list]:
            print(f"{n:5} {where}")
        return 0
    excess = [f"{where}: a function of {n} lines (at most {MAX_FUNCTION})" for n, where in functions if n > MAX_FUNCTION]
    excess += [f"{where}: {n} lines outside tests (at most {MAX_FILE})" for n, where in files if n > MAX_FILE]
    excess += [
        f"{crate}/: {len(names)} public error types ({', '.join(names)}), at most {MAX_ERRORS} per library crate"
        for crate, names in sorted(errors.items())
        if len(names) > MAX_ERRORS
    ]
    for line in excess:
        print(line)
    print(
        f"limits: {len(functions)} functions in {len(files)} files, "
        f"{sum(map(len, errors.values()))} public error types in {len(errors)} library crates, "
        f"{len(excess)} over the limits"
    )
    return 1 if excess else 0


if __name__ == "__main__":
    sys.exit(main())
