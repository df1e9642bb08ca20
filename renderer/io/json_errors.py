"""JSON problems a person can act on: every violation at once, each with its JSON pointer, the line
and column in the file, and a reason in plain words.

The document is parsed by the fast ``json`` module; only when something is wrong is the text scanned
again (``scan``) to find where each reported value or key sits. Schema errors from jsonschema are
turned into sentences here, choosing the branch of an ``anyOf`` that the author evidently meant.
"""
from __future__ import annotations

import difflib
import json
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field, replace
from json.decoder import scanstring
from pathlib import Path
from typing import Any, Iterable

import jsonschema

from ..errors import SceneError
from ..limits import MAX_FILE_BYTES, MAX_INLINE_ITEMS, MAX_JSON_DEPTH

MAX_PROBLEMS = 50  # reported per file; the rest are counted
_MAX_ITEM_ERRORS = 10  # per array, so a huge bad array cannot flood memory
_FLOAT_MAX = 1.7976931348623157e308


@dataclass(frozen=True)
class Problem:
    """One thing wrong at one place. ``key`` points at the property name instead of its value."""

    pointer: str
    reason: str
    hint: str | None = None
    key: bool = False
    line: int = 0
    column: int = 0

    @property
    def where(self) -> str:
        return self.pointer.lstrip("/") or "(top level)"

    def text(self, file: str) -> str:
        hint = f" ({self.hint})" if self.hint else ""
        return f"{file}:{self.line}:{self.column}: {self.where}: {self.reason}{hint}"


class JsonError(SceneError):
    """A JSON scene or job with problems; ``str()`` gives one line per problem."""

    def __init__(self, file: str, problems: list[Problem], more: int = 0) -> None:
        first = problems[0]
        super().__init__(first.reason, file=file, where=first.where, hint=first.hint)
        self.problems = problems
        self.more = more

    def __str__(self) -> str:
        lines = [p.text(self.file or "") for p in self.problems]
        if self.more:
            lines.append(f"{self.file}: ... and {self.more} more problems")
        return "\n".join(lines)


def pointer(parts: Iterable[Any]) -> str:
    """RFC 6901 JSON pointer of a path."""
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def did_you_mean(word: Any, choices: Iterable[Any]) -> str:
    """`` (did you mean 'x'?)`` when ``word`` is close to one of ``choices``, else ``""``."""
    names = [str(c) for c in choices]
    close = difflib.get_close_matches(str(word), names, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def show(value: Any, limit: int = 40) -> str:
    """A value as it looks in JSON, shortened."""
    text = json.dumps(value, allow_nan=True)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# -- where things are in the text ----------------------------------------------------------------
_WS = re.compile(r"[ \t\n\r]*")
_NUMBER = re.compile(r"-?(?:0|[1-9]\d*)(?:\.\d+)?(?:[eE][-+]?\d+)?")
_LITERALS = ("true", "false", "null", "NaN", "Infinity", "-Infinity")  # Python's json reads the last three


@dataclass
class Positions:
    """Character offsets of values and keys by JSON pointer, and what plain parsing hides."""

    values: dict[str, int] = field(default_factory=dict)
    keys: dict[str, int] = field(default_factory=dict)
    duplicates: list[tuple[str, int]] = field(default_factory=list)  # repeated key: pointer, offset


def scan(text: str, wanted: set[str] | None = None, complete: bool = True) -> Positions:
    """Offsets of every value and key (or only of ``wanted`` pointers) in text that ``json.loads``
    accepted, and the repeated keys it silently merged. Iterative, so nesting depth costs no Python stack; with ``complete=False`` it stops
    once everything wanted is found."""
    pos = Positions()
    stack: list[list[Any]] = []  # [bracket, pointer, item count, keys seen]

    def want(p: str) -> bool:
        return wanted is None or p in wanted

    def done() -> bool:
        return not complete and wanted is not None and all(p in pos.values or p in pos.keys for p in wanted)

    def key(i: int, frame: list[Any]) -> tuple[int, str]:
        name, end = scanstring(text, i + 1)
        p = frame[1] + "/" + name.replace("~", "~0").replace("/", "~1")
        if name in frame[3]:
            pos.duplicates.append((p, i))
        frame[3].add(name)
        if want(p):
            pos.keys[p] = i
        end = _WS.match(text, end).end()  # at the colon
        return _WS.match(text, end + 1).end(), p

    i = _WS.match(text, 0).end()
    ptr = ""
    while True:
        if want(ptr):
            pos.values[ptr] = i
        c = text[i]
        if c in "{[":
            i = _WS.match(text, i + 1).end()
            if text[i] in "}]":
                i += 1
            else:
                stack.append([c, ptr, 0, set()])
                if c == "{":
                    i, ptr = key(i, stack[-1])
                else:
                    ptr += "/0"
                continue
        elif c == '"':
            i = scanstring(text, i + 1)[1]
        else:
            m = _NUMBER.match(text, i)
            i = m.end() if m and not text.startswith("-Infinity", i) else \
                i + len(next(t for t in _LITERALS if text.startswith(t, i)))
        if done():
            return pos
        while True:  # after a value: next item, or close containers
            if not stack:
                return pos
            frame = stack[-1]
            i = _WS.match(text, i).end()
            if text[i] == ",":
                i = _WS.match(text, i + 1).end()
                frame[2] += 1
                if frame[0] == "{":
                    i, ptr = key(i, frame)
                else:
                    ptr = f"{frame[1]}/{frame[2]}"
                break
            i += 1
            stack.pop()


def _line_column(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def fail(file: str | Path, text: str, problems: list[Problem]) -> None:
    """Raise a JsonError with every problem located in ``text`` (sorted by position)."""
    shown, more = problems[:MAX_PROBLEMS], max(len(problems) - MAX_PROBLEMS, 0)
    wanted = {p.pointer for p in shown}
    pos = scan(text, wanted, complete=False) if text else Positions()
    located = []
    for p in shown:
        offset = pos.keys.get(p.pointer) if p.key else None
        if offset is None:
            offset = pos.values.get(p.pointer, pos.keys.get(p.pointer, 0))
        line, column = _line_column(text, offset)
        located.append(replace(p, line=line, column=column))
    located.sort(key=lambda p: (p.line, p.column))
    raise JsonError(str(file), located, more)


# -- reading -------------------------------------------------------------------------------------
def read_json(path: Path, kind: str) -> tuple[Any, str]:
    """(document, text) of a JSON file; raises JsonError for anything that is not plain JSON, and a
    one-line SceneError naming the file for anything that is not a readable file.

    ``kind`` names the document in messages ("scene", "job"). The size limit bounds memory."""
    file = str(path)
    if not path.is_file():  # directories, FIFOs, sockets and devices are never opened (a FIFO would block)
        raise SceneError(f"{kind} file not found" if not path.exists() else f"{kind} path is not a file",
                         file=file, hint="check the path")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise JsonError(file, [Problem("", f"the file is {size / 2**20:.0f} MiB; JSON {kind}s are limited to "
                                               f"{MAX_FILE_BYTES // 2**20} MiB",
                                           hint="put big meshes in a USD file and reference it with \"file\"",
                                           line=1, column=1)])
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(f"cannot read the {kind} file: {exc.strerror or exc}", file=file,
                         hint="check the file's permissions") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        before = raw[:exc.start].decode("utf-8", "replace")
        line, column = _line_column(before, len(before))
        raise JsonError(file, [Problem("", f"not UTF-8 text (byte 0x{raw[exc.start]:02x})",
                                       hint="save the file as UTF-8", line=line, column=column)]) from None
    repeated = []

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out = dict(items)
        if len(out) != len(items):
            repeated.append(True)
        return out

    try:
        doc = json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        raise JsonError(file, [_decode_problem(text, exc, kind)]) from None
    except RecursionError:  # far deeper than MAX_JSON_DEPTH: find where the limit is crossed
        ptr, offset = too_deep(text)
        line, column = _line_column(text, offset)
        raise JsonError(file, [replace(_depth_problem(ptr), line=line, column=column)]) from None
    if repeated:
        problems = []
        for p, offset in scan(text).duplicates:
            name = p.rsplit("/", 1)[1].replace("~1", "/").replace("~0", "~")
            line, column = _line_column(text, offset)
            problems.append(Problem(p, f"property '{name}' appears twice in the same object",
                                    hint="JSON keeps only the last one; remove the other", key=True,
                                    line=line, column=column))
        raise JsonError(file, problems[:MAX_PROBLEMS], max(len(problems) - MAX_PROBLEMS, 0))
    return doc, text


def _depth_problem(ptr: str) -> Problem:
    return Problem(ptr, f"nested more than {MAX_JSON_DEPTH} levels deep (arrays and objects inside each other)",
                   hint="no Luces scene or job nests more than a few levels; check what wrote this file")


_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{},]')


def too_deep(text: str) -> tuple[str, int]:
    """(pointer, offset) of the first array or object nested deeper than ``MAX_JSON_DEPTH``, found
    by a flat scan of brackets, commas and strings (for text too deep for ``json.loads`` to parse);
    ("", 0) when none is."""
    stack: list[list[Any]] = []  # [bracket, item index, current key, expecting a key]
    for match in _TOKENS.finditer(text):
        token = match.group()
        frame = stack[-1] if stack else None
        if token in "[{":
            if len(stack) >= MAX_JSON_DEPTH:
                return pointer(f[2] if f[0] == "{" else f[1] for f in stack), match.start()
            stack.append([token, 0, "", token == "{"])
        elif token in "]}":
            if stack:
                stack.pop()
        elif frame is None:
            continue
        elif token == ",":
            frame[1] += 1
            frame[3] = frame[0] == "{"
        elif frame[3]:  # a string where an object expects its key
            try:
                frame[2] = json.loads(token)
            except ValueError:
                frame[2] = token[1:-1]
            frame[3] = False
    return "", 0


def _decode_problem(text: str, exc: json.JSONDecodeError, kind: str) -> Problem:
    if not text.strip():
        return Problem("", "the file is empty", hint=f"a JSON {kind} is an object: {{\"version\": 1, ...}}",
                       line=1, column=1)
    before = text[:exc.pos].rstrip()
    if before.endswith(",") and text[exc.pos:exc.pos + 1] in ("}", "]"):
        line, column = _line_column(text, len(before) - 1)
        return Problem("", f"trailing comma before '{text[exc.pos]}'",
                       hint="JSON allows no comma after the last item; remove it", line=line, column=column)
    if exc.pos == len(text) - len(text.lstrip()) and not before:
        found = text.lstrip()[:1]
        hint = f"a JSON {kind} starts with '{{'"
        if text.lstrip().startswith("#usda"):
            hint = "this is a USD layer; name it .usda"
        return Problem("", f"not JSON: found '{found}' where a value should start", hint=hint,
                       line=exc.lineno, column=exc.colno)
    return Problem("", f"not valid JSON: {exc.msg}", line=exc.lineno, column=exc.colno)


def value_problems(doc: Any) -> list[Problem]:
    """What JSON Schema cannot see, checked before validation (which would otherwise spend its
    time on them, or recurse past Python's stack): inline arrays over ``MAX_INLINE_ITEMS``,
    nesting deeper than ``MAX_JSON_DEPTH``, and numbers that are not finite (NaN, Infinity and
    1e999, which Python's json reads as floats)."""
    problems = []
    stack: list[tuple[Any, tuple]] = [(doc, ())]
    while stack:
        node, path = stack.pop()
        if isinstance(node, list) and len(node) > MAX_INLINE_ITEMS:
            problems.append(Problem(pointer(path), f"{len(node)} items is over the limit of "
                                    f"{MAX_INLINE_ITEMS} items in one inline array",
                                    hint="put big meshes in a USD file and reference it with \"file\""))
            continue
        for k, v in (node.items() if isinstance(node, dict) else enumerate(node)):
            t = type(v)
            if (t is dict or t is list) and len(path) + 1 >= MAX_JSON_DEPTH:
                problems.append(_depth_problem(pointer(path + (k,))))
            elif t is dict or t is list:
                stack.append((v, path + (k,)))
            elif (t is float and not math.isfinite(v)) or (t is int and abs(v) > _FLOAT_MAX):
                problems.append(Problem(pointer(path + (k,)), f"{show(v)} is not a finite 64-bit number",
                                        hint="JSON numbers must be finite"))
    return problems


# -- schema validation -----------------------------------------------------------------------
def _rows(instance: list, width: int, integers: bool) -> bool:
    """True when ``instance`` is plainly a list of ``width``-long rows of numbers (>= 0 integers
    for indices): the fast path that keeps big inline meshes cheap to validate."""
    for row in instance:
        if type(row) is not list or len(row) != width:
            return False
        for v in row:
            t = type(v)
            if integers:
                if t is not int or v < 0:
                    return False
            elif t is not float and t is not int:
                return False
    return True


_STANDARD_ITEMS = jsonschema.Draft202012Validator.VALIDATORS["items"]
_BULK_ROWS = {"#/$defs/vec3": (3, False), "#/$defs/index3": (3, True)}


def _items(validator: Any, items: Any, instance: Any, schema: dict) -> Iterable[Any]:
    bulk = _BULK_ROWS.get(items.get("$ref")) if isinstance(items, dict) else None
    if bulk and isinstance(instance, list) and _rows(instance, *bulk):
        return
    for n, error in enumerate(_STANDARD_ITEMS(validator, items, instance, schema)):
        if n >= _MAX_ITEM_ERRORS:
            return
        yield error


LucesValidator = jsonschema.validators.extend(jsonschema.Draft202012Validator, {"items": _items})


def schema_problems(validator: Any, doc: Any) -> list[Problem]:
    """Every schema violation of ``doc``, in plain words."""
    problems: list[Problem] = []
    for error in validator.iter_errors(doc):
        problems.extend(_convert(error))
        if len(problems) > MAX_PROBLEMS:
            break
    return list(dict.fromkeys(problems))  # jsonschema reports each missing property of a set once per name


_TYPE_WORDS = {"object": "an object", "array": "an array", "string": "a string", "number": "a number",
               "integer": "an integer", "boolean": "true or false", "null": "null"}


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        kind = "a boolean"
    elif isinstance(value, (int, float)):
        kind = "a number"
    elif isinstance(value, str):
        kind = "a string"
    elif isinstance(value, list):
        return f"an array of {len(value)} items"
    elif isinstance(value, dict):
        return "an object"
    else:
        return "null"
    return f"{kind} ({show(value)})"


def _words(types: Iterable[str]) -> str:
    names = list(dict.fromkeys(types))
    return " or ".join(names)


def _type_word(schema: Any, name: str) -> str:
    if name == "object" and isinstance(schema, dict) and "keyframes" in schema.get("properties", {}):
        return 'keyframes ({"keyframes": [...]})'
    return _TYPE_WORDS.get(name, name)


def _convert(error: Any, elsewhere: dict[str, str] | None = None) -> list[Problem]:
    path = pointer(error.absolute_path)
    v, vv, inst = error.validator, error.validator_value, error.instance
    if v in ("anyOf", "oneOf"):
        return _branch(error)
    if v == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        out = []
        for name in (k for k in inst if k not in known):
            reason = (elsewhere or {}).get(name) or f"unknown property '{name}'" + did_you_mean(name, known)
            out.append(Problem(pointer(list(error.absolute_path) + [name]), reason, key=True))
        return out
    if v == "required":
        return [Problem(path, f"missing required property '{name}'") for name in vv if name not in inst]
    if v == "type":
        names = vv if isinstance(vv, list) else [vv]
        if not error.absolute_path:
            return [Problem(path, f"the top level must be an object ({{...}}), not {_describe(inst)}")]
        return [Problem(path, f"expected {_words(_type_word(error.schema, n) for n in names)}, got {_describe(inst)}")]
    simple = {
        "minimum": lambda: f"{show(inst)} is below the minimum {show(vv)}",
        "maximum": lambda: f"{show(inst)} is above the maximum {show(vv)}",
        "exclusiveMinimum": lambda: f"{show(inst)} must be greater than {show(vv)}",
        "exclusiveMaximum": lambda: f"{show(inst)} must be less than {show(vv)}",
        "minItems": lambda: f"has {len(inst)} items; at least {vv} are needed",
        "maxItems": lambda: f"has {len(inst)} items; at most {vv} are allowed",
        "minLength": lambda: "must not be empty" if vv == 1 else f"must be at least {vv} characters long",
        "maxLength": lambda: f"is {len(inst)} characters long; at most {vv} are allowed",
        "uniqueItems": lambda: "has repeated items",
        "enum": lambda: f"{show(inst)} is not one of {', '.join(show(x) for x in vv)}" + did_you_mean(inst, vv),
        "const": lambda: f"{show(inst)} is not {show(vv)}",
        "pattern": lambda: (f"{show(inst)} is not a valid name: use letters, digits and _, not starting with a digit"
                            if vv == "^[A-Za-z_][A-Za-z0-9_]*$" else f"{show(inst)} does not match the pattern {vv}"),
    }
    if v in simple:
        return [Problem(path, simple[v]())]
    return [Problem(path, error.message)]


def _discriminator(schema: Any) -> tuple[str, Any] | None:
    """(property, value) of the ``const`` property that tells an ``anyOf`` branch apart."""
    for name, sub in _props(schema).items():
        if isinstance(sub, dict) and "const" in sub:
            return name, sub["const"]
    return None


def _branch(error: Any) -> list[Problem]:
    """Report the ``anyOf`` branch the author meant: drop branches of the wrong type, then those
    whose discriminator (e.g. ``kind``) differs, then those missing their defining property."""
    path = pointer(error.absolute_path)
    inst, branches_schema = error.instance, error.validator_value
    groups: dict[int, list[Any]] = defaultdict(list)
    for sub in error.context:
        groups[sub.schema_path[0]].append(sub)
    branches = [(i, groups.get(i, [])) for i in range(len(branches_schema))]

    def root(errs: list[Any], keyword: str) -> list[Any]:
        return [e for e in errs if e.validator == keyword and not e.relative_path]

    typed = [(i, errs) for i, errs in branches if not root(errs, "type")]
    if not typed:
        names = [_type_word(e.schema, n) for _, errs in branches for e in root(errs, "type")
                 for n in (e.validator_value if isinstance(e.validator_value, list) else [e.validator_value])]
        return [Problem(path, f"expected {_words(names)}, got {_describe(inst)}")]
    labels = {i: _discriminator(branches_schema[i]) for i, _ in typed}
    mismatched = {i for i, errs in typed
                  if any(e.validator == "const" and len(e.relative_path) == 1 for e in errs)}
    survivors = [(i, errs) for i, errs in typed if i not in mismatched]
    complete = [(i, errs) for i, errs in survivors if not root(errs, "required")]
    if mismatched and not complete and isinstance(inst, dict):
        name = next(labels[i][0] for i in mismatched if labels[i])
        allowed = [labels[i][1] for i, _ in typed if labels[i] and labels[i][0] == name]
        if name in inst:
            return [Problem(pointer(list(error.absolute_path) + [name]),
                            f"{show(inst[name])} is not one of {', '.join(show(a) for a in allowed)}"
                            + did_you_mean(inst[name], allowed))]
    if not complete:
        options = []
        for i, errs in survivors or typed:
            missing = list(dict.fromkeys(n for e in root(errs, "required") for n in e.validator_value if n not in inst))
            option = " and ".join(f"'{n}'" for n in missing)
            if option and option not in options:
                options.append(option)
        if options:
            return [Problem(path, f"missing {' or '.join(options)}")]
        complete = survivors or typed
    chosen, errs = min(complete, key=lambda b: len(b[1]))
    return [p for e in errs for p in _convert(e, _misplaced(branches_schema, chosen, labels, inst))]


def _misplaced(branches: list[Any], chosen: int, labels: dict[int, Any], inst: Any) -> dict[str, str]:
    """Reasons for properties that exist, but only in other branches than the chosen one."""
    mine = _props(branches[chosen])
    owners: dict[str, list[int]] = defaultdict(list)
    for i, branch in enumerate(branches):
        for name in _props(branch):
            if i != chosen and name not in mine:
                owners[name].append(i)
    label = labels.get(chosen)
    reasons = {}
    for name, where in owners.items():
        values = [labels[i][1] for i in where if labels.get(i)]
        if label and values:
            reasons[name] = (f"'{name}' does not apply when {label[0]} is {show(label[1])} (only when it is "
                             f"{' or '.join(show(v) for v in values)})")
        elif isinstance(inst, dict):
            used = [f"'{k}'" for k in inst if k in mine]
            reasons[name] = f"'{name}' cannot be used together with {', '.join(used) or 'the other properties'}"
    return reasons


def _props(schema: Any) -> dict:
    return schema.get("properties", {}) if isinstance(schema, dict) else {}
