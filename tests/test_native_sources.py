"""The layout of the native FMU's C sources (``reducer_fmu/fmu/native/*.c``, ``*.h``), read as text.

One concept per ``.c`` file, each with its own header, and the files in layers: a file calls
(and includes the headers of) only files below it, so that each concept can be read, changed
and tested without the ones above it. No compiler is needed: a small scanner finds the
function definitions and calls after comments, strings and preprocessor lines are removed,
which is enough for this code: no function pointers between files, no macros that call.
"""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from reducer_fmu.fmu.native import binding

SOURCE_DIR = binding.SOURCE_DIR
MAX_LINES = 500
STANDARD_HEADER = "fmi2_api.h"  # the FMI 2.0 functions: defined in evr_fmi2.c and evr_state.c
NOT_CALLS = {"if", "for", "while", "switch", "return", "sizeof"}

_LEXEMES = re.compile(r'//[^\n]*|/\*.*?\*/|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)
_DIRECTIVE = re.compile(r"^[ \t]*#(?:[^\n]*\\\n)*[^\n]*", re.M)
_TOKEN = re.compile(r"[A-Za-z_]\w*|\S")
_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*"([^"]+)"', re.M)
_ANY_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*[<"]([^>"]+)[>"]', re.M)
_IDENT = re.compile(r"[A-Za-z_]\w*")


def _code(text: str) -> str:
    """``text`` without comments, string and character literals, and preprocessor lines."""
    text = _LEXEMES.sub(lambda m: '""' if m.group(0)[0] in "\"'" else " ", text)
    return _DIRECTIVE.sub(" ", text)


def _closing(tokens: list, i: int) -> int:
    """The index of the ``)`` that closes the ``(`` at ``i``."""
    depth = 0
    for j in range(i, len(tokens)):
        depth += {"(": 1, ")": -1}.get(tokens[j], 0)
        if depth == 0:
            return j
    raise ValueError("unbalanced parentheses")


def parse_c(text: str):
    """``(definitions, calls)`` of one .c file: {function name: static?} and the names it calls."""
    tokens = _TOKEN.findall(_code(text))
    defs, calls = {}, set()
    depth, start, in_body, i = 0, 0, False, 0
    while i < len(tokens):
        t = tokens[i]
        if depth == 0 and t == "(" and i and _IDENT.fullmatch(tokens[i - 1]):
            j = _closing(tokens, i)
            if j + 1 < len(tokens) and tokens[j + 1] == "{":
                defs[tokens[i - 1]] = "static" in tokens[start:i - 1]
                in_body, i = True, j + 1
                continue
        if t == "{":
            depth += 1
        elif t == "}":
            depth -= 1
            if depth == 0:
                in_body, start = False, i + 1
        elif t == ";" and depth == 0:
            start = i + 1
        elif (in_body and _IDENT.fullmatch(t) and t not in NOT_CALLS and i + 1 < len(tokens)
              and tokens[i + 1] == "("):
            calls.add(t)
        i += 1
    return defs, calls


def declared(text: str) -> set:
    """The names a header declares as functions (any identifier followed by ``(``)."""
    tokens = _TOKEN.findall(_code(text))
    return {t for t, nxt in zip(tokens, tokens[1:]) if nxt == "(" and _IDENT.fullmatch(t)}


def sources(source_dir: Path = SOURCE_DIR) -> dict:
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(source_dir.glob("*.[ch]"))}


def call_graph(files: dict) -> dict:
    """{A.c: {B.c, ...}}: A calls a function that B defines (B's own statics excluded)."""
    parsed = {name: parse_c(text) for name, text in files.items() if name.endswith(".c")}
    owner = {}
    for name, (defs, _) in parsed.items():
        for fn, static in defs.items():
            if not static:
                assert fn not in owner, f"{fn} is defined in both {owner[fn]} and {name}"
                owner[fn] = name
    return {name: {owner[fn] for fn in calls if fn not in defs and fn in owner}
            for name, (defs, calls) in parsed.items()}


def include_graph(files: dict) -> dict:
    """{A: {B, ...}} by file stem: A.c or A.h includes B.h (a header without a .c is its own node)."""
    graph = {}
    for name, text in files.items():
        stem = Path(name).stem
        graph.setdefault(stem, set()).update(Path(h).stem for h in _INCLUDE.findall(text) if Path(h).stem != stem)
    return graph


def cycle(graph: dict) -> list:
    """A cycle of ``graph`` as [a, b, ..., a], or [] when it is acyclic (depth-first search)."""
    state, path = {}, []

    def visit(node):
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = "done"
        path.pop()
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def _stem_graph(graph: dict) -> dict:
    return {Path(a).stem: {Path(b).stem for b in bs} for a, bs in graph.items()}


# ----------------------------------------------------------------- the layout
def test_no_file_is_over_500_lines():
    sizes = {name: len(text.splitlines()) for name, text in sources().items()}
    assert {n: s for n, s in sizes.items() if s > MAX_LINES} == {}, sizes


def test_every_c_file_has_its_own_header():
    files = sources()
    for name, text in files.items():
        if not name.endswith(".c"):
            continue
        header = Path(name).stem + ".h"
        assert header in files, f"{name} has no header {header}"
        # first, so that the header is seen to compile on its own
        assert _ANY_INCLUDE.findall(text)[:1] == [header], f"{name} does not include {header} first"
        own = declared(files[header]) | declared(files[STANDARD_HEADER])
        exported = {fn for fn, static in parse_c(text)[0].items() if not static}
        assert exported <= own, f"{name} defines {sorted(exported - own)}, which {header} does not declare"


def test_no_two_c_files_call_into_each_other():
    graph = call_graph(sources())
    assert cycle(graph) == [], f"the C files call in a circle: {' -> '.join(cycle(graph))}"


def test_no_file_includes_the_header_of_a_file_above_it():
    # the include edges with the call edges: a lower file does not even see a higher file's functions
    files = sources()
    graph = include_graph(files)
    for a, bs in _stem_graph(call_graph(files)).items():
        graph[a] |= bs
    assert cycle(graph) == [], f"the C files include or call in a circle: {' -> '.join(cycle(graph))}"


def test_the_binding_lists_every_source_and_header():
    # the FMU ships FMI_SOURCES + HEADERS and lists FMI_SOURCES as <SourceFiles>: a file left
    # out would break the source-only build
    files = sources()
    assert sorted(binding.FMI_SOURCES) == sorted(n for n in files if n.endswith(".c"))
    assert sorted(binding.HEADERS) == sorted(n for n in files if n.endswith(".h"))
    assert set(binding.CORE_SOURCES) <= set(binding.FMI_SOURCES)
    # the compiled core of the pythonfmu FMU is complete without the FMI layer
    graph = call_graph(files)
    assert all(graph[c] <= set(binding.CORE_SOURCES) for c in binding.CORE_SOURCES), graph


# ----------------------------------------------------------------- the checks themselves
def test_the_scanner_sees_definitions_and_calls():
    files = sources()
    defs, calls = parse_c(files["evr_fmi2.c"])
    assert defs["fmi2DoStep"] is False and defs["check_validity"] is True
    assert {"evr_core_step", "evr_log", "strcmp"} <= calls and "if" not in calls
    graph = call_graph(files)
    assert "evr_core.c" in graph["evr_fmi2.c"] and "evr_fmi2.c" in graph["evr_state.c"]
    assert parse_c('static int f(void) { return g("h(", 1); }\nint g(const char *s, int k) { /* f( */ return k; }')\
        == ({"f": True, "g": False}, {"g"})


def test_a_planted_mutual_call_is_a_cycle(tmp_path):
    # evr_core.c reads the model's tables: the model calling back into the core closes a circle
    for p in SOURCE_DIR.glob("*.[ch]"):
        shutil.copy2(p, tmp_path / p.name)
    model = tmp_path / "evr_model.c"
    model.write_text(model.read_text(encoding="utf-8")
                     + "\nint evr_model_planted(const evr_core *c) { return evr_core_state_size(c); }\n",
                     encoding="utf-8")
    graph = call_graph(sources(tmp_path))
    assert "evr_core.c" in graph["evr_model.c"] and "evr_model.c" in graph["evr_core.c"]
    found = cycle(graph)
    assert found and found[0] == found[-1], graph


@pytest.mark.parametrize("graph, expected", [({"a": {"b"}, "b": {"c"}, "c": set()}, []),
                                             ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
                                             ({"a": {"a"}}, ["a", "a"])])
def test_cycle(graph, expected):
    assert cycle(graph) == expected
