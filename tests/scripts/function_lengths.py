#!/usr/bin/env python3
"""Function lengths in formats/, tools/ and player/ (the house rule: a function fits on one
screen, at most 120 lines from its signature to its closing brace).

usage: function_lengths.py ROOT [--limit 120] [--top 10]

Prints the longest functions (file:line, lines, name) and exits 1 naming every function over the
limit. A C++ scanner, not a parser: it skips comments, string and character literals, treats
namespace / class / struct / enum / extern bodies as scopes that hold functions, counts a lambda
or block inside a function as part of it, and steps over constructor member-initialiser braces.
"""
import os
import re
import sys

DIRS = ("formats", "tools", "player")
SCOPE_WORDS = re.compile(r"\b(namespace|class|struct|union|enum|extern)\b")


def strip_code(text):
    """The text with comments and literals blanked (newlines kept, so lines still count)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            end = text.find(")" + (m.group(1) if m else "") + '"', i)
            j = n if end < 0 else end + len(m.group(1) if m else "") + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # digit separator 1'000
                out.append(c)
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (min(j, n) - i - 1) + (c if j < n else ""))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """(first line, last line, name) of every function defined in the file."""
    code = strip_code(open(path, encoding="utf-8", errors="replace").read())
    # Preprocessor lines (with their continuations) hold no definitions.
    code = re.sub(r"(?m)^[ \t]*#(?:.*\\\n)*.*$", lambda m: re.sub(r"[^\n]", " ", m.group(0)), code)
    found = []
    stack = []  # "scope" | ("fn", start line, name) | "other" | "init"
    header, header_line, line = "", None, 1
    for i, c in enumerate(code):
        if c == "\n":
            line += 1
        in_scope = all(s == "scope" or s == "init" for s in stack)
        if c == "{":
            if not in_scope:
                stack.append("other")
                continue
            h = header.strip()
            prev = code[:i].rstrip()[-1:] if code[:i].rstrip() else ""
            if stack and stack[-1] == "init" or (re.search(r"\)\s*:", h) and (prev.isalnum() or prev in "_>")):
                stack.append("init")  # a member initialiser a_{...} before the body
                header += "{"
                continue
            if "(" not in h and SCOPE_WORDS.search(h):
                stack.append("scope")
            elif "(" in h and "=" not in h.split("(")[0]:
                name = re.findall(r"([~\w:]+(?:operator\s*\S+)?)\s*\(", h)
                stack.append(("fn", header_line or line, name[0] if name else "?"))
            else:
                stack.append("other")
            header, header_line = "", None
        elif c == "}":
            top = stack.pop() if stack else "scope"
            if isinstance(top, tuple):
                found.append((top[1], line, top[2]))
            if top == "init":
                header += "}"
                continue
            if all(s == "scope" or s == "init" for s in stack):
                header, header_line = "", None
        elif in_scope:
            if c == ";":
                header, header_line = "", None
            else:
                if header_line is None and not c.isspace():
                    header_line = line
                header += c
    return found


def main():
    args = sys.argv[1:]
    root = args[0] if args else "."
    limit = int(args[args.index("--limit") + 1]) if "--limit" in args else 120
    top = int(args[args.index("--top") + 1]) if "--top" in args else 10
    rows = []
    for d in DIRS:
        for dirpath, _, files in os.walk(os.path.join(root, d)):
            for f in sorted(files):
                if f.endswith((".cpp", ".h")):
                    p = os.path.join(dirpath, f)
                    for a, b, name in functions(p):
                        rows.append((b - a + 1, os.path.relpath(p, root), a, name))
    rows.sort(key=lambda r: (-r[0], r[1], r[2]))
    print(f"longest functions in {', '.join(DIRS)} (limit {limit} lines):")
    for n, p, a, name in rows[:top]:
        print(f"  {n:4d}  {p}:{a}  {name}")
    over = [r for r in rows if r[0] > limit]
    for n, p, a, name in over:
        print(f"function_lengths: {p}:{a}: {name} is {n} lines (limit {limit})")
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
