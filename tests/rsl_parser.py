"""A real parser and checker for the RSL subset the exporter emits, and a RIB parser.

Aqsis is not installable here, so the tests cannot run ``aqsl``. This module
stands in for it, modelled on Aqsis 1.8's own grammar
(``libs/slcomp/parse/parser.yy`` and ``scanner.ll``):

* **Preprocessor**: ``/* */`` and ``//`` comments, ``#include "file"``
  (relative to the including file, then the include folders — ``aqsl -I``),
  object-like ``#define``/``#undef``, ``#ifdef``/``#ifndef``/``#else``/``#endif``
  (include guards), ``#pragma`` ignored; anything else is an error.
* **Lexer**: aqsl's number forms (``1``, ``1.5``, ``.5``, ``1e-05``), strings,
  identifiers, operators; a stray character is an error (aqsl would drop it).
* **Parser** (recursive descent): function definitions with typed formals
  (``float a, b; color c``), the ``surface`` shader with typed parameters and
  defaults, declarations, ``= += -= *= /=`` assignments, ``if``/``else``,
  ``while``, ``for``, ``return``, ``break``/``continue``, blocks; expressions
  with aqsl's precedence (``+ -`` < ``^`` < ``* /`` < ``.`` < unary ``-`` <
  casts and calls), triples ``(a, b, c)``, type casts ``color (…)``; relations
  (``< <= > >= == !=``, ``&& || !``) only where aqsl allows them — in
  conditions and before ``?`` of a ternary.
* **Checker**: every called function is defined earlier or an RSL built-in
  (explicit table with signatures); every variable is declared before use in
  an enclosing scope (a function sees its own names and the shader globals
  only, as in aqsl); no redeclaration; argument counts and types; assignments
  and initialisers type-compatible (float promotes to any triple; point,
  vector, normal mix; color and point do not); exactly one ``return`` in a
  non-void function, none elsewhere (an aqsl rule); no variables outside a
  function or shader; shader parameters typed with constant defaults.

The RIB part tokenises RIB (comments, strings, arrays, numbers), checks
balanced ``…Begin``/``…End`` blocks, where each request may appear, and per
request its arguments (a ``PatchMesh`` of nu×nv needs nu·nv·3 floats).
"""

from __future__ import annotations

import os
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

_F32 = np.float32


class RSLError(Exception):
    """Malformed RSL (preprocessor, lexer, parser or checker), with file and line."""

    def __init__(self, message, file="<input>", line=0):
        self.file = file
        self.line = line
        super().__init__(f"{file}:{line}: {message}")


class RIBError(Exception):
    """Malformed RIB, with the line number."""

    def __init__(self, message, line=0):
        self.line = line
        super().__init__(f"line {line}: {message}")


# ==========================================================================
# Tokens and lexer
# ==========================================================================

@dataclass(frozen=True)
class Token:
    kind: str      # ident | number | string | op | eof
    text: str
    file: str
    line: int

    def __repr__(self):
        return f"{self.kind}:{self.text!r}@{self.line}"


KEYWORDS = frozenset("""
break continue else float point vector normal string void matrix color for if return while
uniform varying output extern atmosphere surface volume displacement imager attribute option
rendererinfo incident opposite transformation light lightsource illuminate illuminance solar
gather texture environment bump shadow occlusion textureinfo rayinfo
""".split())

_RELOPS = ("<", "<=", ">", ">=", "==", "!=")
TYPES = ("float", "point", "vector", "normal", "string", "void", "matrix", "color")
SHADER_TYPES = ("surface", "displacement", "light", "volume", "imager", "transformation")

_NUMBER = r"(?:\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\d+)"
_TOKEN = re.compile(
    r"(?P<ws>[ \t\r\f\v]+)"
    r"|(?P<number>" + _NUMBER + r")(?![A-Za-z_0-9.])"
    r"|(?P<ident>[A-Za-z_][A-Za-z0-9_]*)"
    r'|(?P<string>"(?:\\.|[^\\"\n])*")'
    r"|(?P<op>\+=|-=|\*=|/=|&&|\|\||<=|>=|==|!=|[;{},:=()\[\].!\-+*/<>^?])"
)


def lex_line(text: str, file: str, line: int) -> list[Token]:
    """Tokens of one (comment-free) source line."""
    out = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            ch = text[pos]
            if ch == '"':
                raise RSLError("unterminated string", file, line)
            raise RSLError(f"unexpected character {ch!r}", file, line)
        kind = m.lastgroup
        if kind != "ws":
            out.append(Token(kind, m.group(), file, line))
        pos = m.end()
    return out


def strip_comments(text: str, file: str) -> str:
    """Replace ``/* */`` and ``//`` comments by spaces (newlines kept); strings are respected."""
    out = []
    i = 0
    n = len(text)
    line = 1
    while i < n:
        ch = text[i]
        if ch == '"':
            j = i + 1
            while j < n and text[j] != '"' and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            if end < 0:
                raise RSLError("unterminated /* comment", file, line)
            body = text[i:end + 2]
            out.append("".join("\n" if c == "\n" else " " for c in body))
            line += body.count("\n")
            i = end + 2
            continue
        if text.startswith("//", i):
            end = text.find("\n", i)
            end = n if end < 0 else end
            out.append(" " * (end - i))
            i = end
            continue
        if ch == "\n":
            line += 1
        out.append(ch)
        i += 1
    return "".join(out)


# ==========================================================================
# Preprocessor
# ==========================================================================

@dataclass
class Macro:
    name: str
    tokens: list
    file: str
    line: int

    @property
    def text(self) -> str:
        return " ".join(t.text for t in self.tokens)


class Preprocessor:
    """Resolves includes, guards and object-like macros into one token list.

    ``files`` optionally maps file names to texts (a virtual folder for tests);
    otherwise files are read from disk relative to the including file and then
    to ``include_dirs``.
    """

    MAX_DEPTH = 40

    def __init__(self, include_dirs=(), files=None):
        self.include_dirs = [pathlib.Path(d) for d in include_dirs]
        self.virtual = files is not None
        self.files = dict(files or {})
        self.defines: dict[str, Macro] = {}
        self.included: list[str] = []

    # -- files -------------------------------------------------------------
    def _read(self, name: str, relative_to, file, line) -> tuple[str, str]:
        if self.virtual:
            if name in self.files:
                return name, self.files[name]
            raise RSLError(f"#include \"{name}\": no such file", file, line)
        candidates = []
        if relative_to is not None:
            candidates.append(pathlib.Path(relative_to).parent / name)
        candidates += [d / name for d in self.include_dirs]
        for c in candidates:
            if c.is_file():
                return str(c), c.read_text(encoding="ascii")
        raise RSLError(f"#include \"{name}\": not found (searched "
                       + ", ".join(str(c.parent) for c in candidates) + ")", file, line)

    def run_file(self, path) -> list[Token]:
        path = pathlib.Path(path)
        try:
            text = path.read_text(encoding="ascii")
        except UnicodeDecodeError as exc:
            raise RSLError(f"not ASCII (byte {exc.start})", str(path), 0) from None
        return self._process(str(path), text, 0)

    def run_text(self, text: str, name: str = "<input>") -> list[Token]:
        return self._process(name, text, 0)

    # -- expansion ---------------------------------------------------------
    def _expand(self, tokens, disabled=frozenset()):
        out = []
        for tok in tokens:
            if tok.kind == "ident" and tok.text in self.defines and tok.text not in disabled:
                macro = self.defines[tok.text]
                body = [Token(t.kind, t.text, tok.file, tok.line) for t in macro.tokens]
                out.extend(self._expand(body, disabled | {tok.text}))
            else:
                out.append(tok)
        return out

    # -- directives ----------------------------------------------------------
    def _process(self, file: str, text: str, depth: int) -> list[Token]:
        if depth > self.MAX_DEPTH:
            raise RSLError("#include nested too deeply (an include cycle without a guard?)", file, 0)
        self.included.append(file)
        text = strip_comments(text, file)
        lines = text.split("\n")
        out: list[Token] = []
        stack = []   # (was_active, branch_active, seen_else, line)
        active = True
        i = 0
        while i < len(lines):
            lineno = i + 1
            raw = lines[i]
            while raw.endswith("\\") and i + 1 < len(lines):   # line continuation
                i += 1
                raw = raw[:-1] + lines[i]
            i += 1
            stripped = raw.strip()
            if stripped.startswith("#"):
                directive = stripped[1:].strip()
                m = re.match(r"([A-Za-z]+)\s*(.*)$", directive)
                if not m:
                    raise RSLError(f"malformed preprocessor line {stripped!r}", file, lineno)
                word, rest = m.group(1), m.group(2).strip()
                if word in ("ifdef", "ifndef"):
                    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", rest):
                        raise RSLError(f"#{word} needs one macro name, got {rest!r}", file, lineno)
                    cond = (rest in self.defines) == (word == "ifdef")
                    stack.append((active, active and cond, False, lineno))
                    active = active and cond
                elif word == "else":
                    if not stack:
                        raise RSLError("#else without #ifdef/#ifndef", file, lineno)
                    was, branch, seen_else, start = stack.pop()
                    if seen_else:
                        raise RSLError("second #else", file, lineno)
                    stack.append((was, was and not branch, True, start))
                    active = was and not branch
                elif word == "endif":
                    if not stack:
                        raise RSLError("#endif without #ifdef/#ifndef", file, lineno)
                    was, _, _, _ = stack.pop()
                    active = was
                elif not active:
                    continue
                elif word == "include":
                    m2 = re.fullmatch(r'"([^"]+)"', rest)
                    if not m2:
                        raise RSLError(f"#include needs a quoted file name, got {rest!r}", file, lineno)
                    name, body = self._read(m2.group(1), None if self.virtual else file, file, lineno)
                    out.extend(self._process(name, body, depth + 1))
                elif word == "define":
                    m2 = re.match(r"([A-Za-z_][A-Za-z0-9_]*)(\(?)\s*(.*)$", rest)
                    if not m2:
                        raise RSLError(f"#define needs a name, got {rest!r}", file, lineno)
                    if m2.group(2):
                        raise RSLError("function-like macros are not in the emitted subset", file, lineno)
                    name = m2.group(1)
                    if name in KEYWORDS:
                        raise RSLError(f"#define of the keyword {name!r}", file, lineno)
                    body = lex_line(m2.group(3), file, lineno)
                    if name in self.defines and \
                            [t.text for t in self.defines[name].tokens] != [t.text for t in body]:
                        raise RSLError(f"macro {name!r} redefined differently "
                                       f"(first at {self.defines[name].file}:{self.defines[name].line})",
                                       file, lineno)
                    self.defines[name] = Macro(name, body, file, lineno)
                elif word == "undef":
                    self.defines.pop(rest, None)
                elif word == "pragma":
                    pass
                else:
                    raise RSLError(f"unsupported preprocessor directive #{word}", file, lineno)
                continue
            if active:
                out.extend(self._expand(lex_line(raw, file, lineno)))
        if stack:
            raise RSLError("#ifdef/#ifndef without #endif", file, stack[-1][3])
        return out


# ==========================================================================
# AST
# ==========================================================================

@dataclass
class Node:
    tok: Token = field(repr=False, compare=False)


@dataclass
class Number(Node):
    text: str = ""


@dataclass
class String(Node):
    value: str = ""


@dataclass
class Var(Node):
    name: str = ""


@dataclass
class Call(Node):
    name: str = ""
    args: list = field(default_factory=list)


@dataclass
class Binary(Node):
    op: str = ""
    left: Node = None
    right: Node = None


@dataclass
class Unary(Node):
    op: str = ""
    operand: Node = None


@dataclass
class Cast(Node):
    type: str = ""
    space: str | None = None
    operand: Node = None


@dataclass
class Triple(Node):
    items: list = field(default_factory=list)


@dataclass
class Ternary(Node):
    cond: Node = None
    a: Node = None
    b: Node = None


@dataclass
class Relation(Node):
    op: str = ""
    left: Node = None
    right: Node = None


@dataclass
class Logical(Node):
    op: str = ""          # && || !
    left: Node = None
    right: Node = None    # None for !


@dataclass
class AssignExpr(Node):
    name: str = ""
    op: str = "="
    value: Node = None


@dataclass
class VarDecl(Node):
    type: str = ""
    name: str = ""
    init: Node | None = None
    detail: str | None = None
    output: bool = False


@dataclass
class Decl(Node):
    vars: list = field(default_factory=list)


@dataclass
class ExprStmt(Node):
    expr: Node = None


@dataclass
class Block(Node):
    body: list = field(default_factory=list)


@dataclass
class If(Node):
    cond: Node = None
    then: Node = None
    otherwise: Node | None = None


@dataclass
class While(Node):
    cond: Node = None
    body: Node = None


@dataclass
class For(Node):
    init: Node = None
    cond: Node = None
    step: Node = None
    body: Node = None


@dataclass
class Return(Node):
    value: Node = None


@dataclass
class LoopMod(Node):
    word: str = ""


@dataclass
class FunctionDef(Node):
    name: str = ""
    return_type: str = "void"
    params: list = field(default_factory=list)
    body: Block = None


@dataclass
class ShaderDef(Node):
    kind: str = ""
    name: str = ""
    params: list = field(default_factory=list)
    body: Block = None


@dataclass
class Program:
    definitions: list


# ==========================================================================
# Parser
# ==========================================================================

class Parser:
    """Recursive descent over the token list (aqsl's grammar, the subset we emit)."""

    def __init__(self, tokens: list[Token]):
        last = tokens[-1] if tokens else Token("eof", "", "<input>", 0)
        self.toks = list(tokens) + [Token("eof", "<end of input>", last.file, last.line)]
        self.i = 0

    # -- helpers -------------------------------------------------------------
    @property
    def cur(self) -> Token:
        return self.toks[self.i]

    def peek(self, k=1) -> Token:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def error(self, message, tok=None):
        tok = tok or self.cur
        raise RSLError(message, tok.file, tok.line)

    def at(self, text, kind=None) -> bool:
        t = self.cur
        return t.text == text and (kind is None or t.kind == kind) and t.kind != "string"

    def accept(self, text) -> Token | None:
        if self.at(text):
            t = self.cur
            self.i += 1
            return t
        return None

    def expect(self, text) -> Token:
        if not self.at(text):
            self.error(f"expected {text!r}, found {self.cur.text!r}")
        t = self.cur
        self.i += 1
        return t

    def ident(self) -> Token:
        t = self.cur
        if t.kind != "ident" or t.text in KEYWORDS:
            self.error(f"expected an identifier, found {t.text!r}")
        self.i += 1
        return t

    def is_type(self, k=0) -> bool:
        t = self.peek(k)
        return t.kind == "ident" and t.text in TYPES

    # -- top level -------------------------------------------------------------
    def parse(self) -> Program:
        defs = []
        while self.cur.kind != "eof":
            defs.append(self.definition())
        if not defs:
            self.error("no shader or function definition")
        return Program(defs)

    def definition(self):
        t = self.cur
        if t.kind == "ident" and t.text in SHADER_TYPES:
            return self.shader()
        if self.is_type() or t.text in ("uniform", "varying"):
            # typespec IDENT '(' : function; typespec IDENT ... ';' : a global variable
            j = 1 + (1 if t.text in ("uniform", "varying") else 0)
            if self.peek(j).kind == "ident" and self.peek(j + 1).text == "(":
                return self.function()
            self.error("variables are not allowed outside a function or shader")
        if t.kind == "ident" and self.peek().text == "(":
            return self.function()
        self.error(f"expected a shader or function definition, found {t.text!r}")

    def typespec(self):
        detail = None
        if self.cur.text in ("uniform", "varying"):
            detail = self.cur.text
            self.i += 1
        if not self.is_type():
            self.error(f"expected a type, found {self.cur.text!r}")
        type_ = self.cur.text
        self.i += 1
        return detail, type_

    def formals(self, in_shader: bool):
        params = []
        if self.at(")"):
            return params
        while True:
            output = bool(self.accept("output"))
            detail, type_ = self.typespec()
            if type_ == "void":
                self.error("a parameter cannot be void")
            while True:
                name = self.ident()
                if self.at("["):
                    self.error("arrays are not in the emitted subset")
                init = None
                if self.accept("="):
                    init = self.expression()
                elif in_shader:
                    self.error(f"shader parameter {name.text!r} needs a default value", name)
                params.append(VarDecl(name, type_, name.text, init, detail, output))
                if not self.accept(","):
                    break
            if self.accept(";"):
                if self.at(")"):
                    break
                continue
            break
        return params

    def function(self) -> FunctionDef:
        start = self.cur
        ret = "void"
        if self.is_type() or self.cur.text in ("uniform", "varying"):
            _, ret = self.typespec()
        name = self.ident()
        self.expect("(")
        params = self.formals(in_shader=False)
        self.expect(")")
        body = self.block()
        return FunctionDef(start, name.text, ret, params, body)

    def shader(self) -> ShaderDef:
        kind = self.cur
        self.i += 1
        name = self.ident()
        self.expect("(")
        params = self.formals(in_shader=True)
        self.expect(")")
        body = self.block()
        return ShaderDef(kind, kind.text, name.text, params, body)

    # -- statements -------------------------------------------------------------
    def block(self) -> Block:
        start = self.expect("{")
        body = []
        while not self.at("}"):
            if self.cur.kind == "eof":
                self.error("missing '}'", start)
            body.append(self.statement())
        self.expect("}")
        return Block(start, body)

    def statement(self):
        t = self.cur
        if self.at("{"):
            return self.block()
        if self.accept(";"):
            return Block(t, [])
        if t.text == "if" and t.kind == "ident":
            self.i += 1
            cond = self.condition()
            then = self.statement()
            other = self.statement() if self.accept("else") else None
            return If(t, cond, then, other)
        if t.text == "while" and t.kind == "ident":
            self.i += 1
            cond = self.condition()
            return While(t, cond, self.statement())
        if t.text == "for" and t.kind == "ident":
            self.i += 1
            self.expect("(")
            init = self.expression()
            self.expect(";")
            cond = self.relation_or_expression()
            self.expect(";")
            step = self.expression()
            self.expect(")")
            return For(t, init, cond, step, self.statement())
        if t.text == "return" and t.kind == "ident":
            self.i += 1
            value = self.expression()
            self.expect(";")
            return Return(t, value)
        if t.text in ("break", "continue") and t.kind == "ident":
            self.i += 1
            if self.cur.kind == "number":
                self.i += 1
            self.expect(";")
            return LoopMod(t, t.text)
        if self.is_type() or t.text in ("uniform", "varying"):
            j = 1 + (1 if t.text in ("uniform", "varying") else 0)
            if self.peek(j).kind == "ident" and self.peek(j + 1).text == "(":
                return self.function()      # nested function definition
            return self.declaration()
        if t.text == "extern":
            self.error("extern declarations are not in the emitted subset")
        if t.kind == "ident" and t.text not in KEYWORDS:
            nxt = self.peek().text
            if nxt in ("=", "+=", "-=", "*=", "/="):
                expr = self.assignment()
                self.expect(";")
                return ExprStmt(t, expr)
            if nxt == "(":
                expr = self.call()
                self.expect(";")
                return ExprStmt(t, expr)
        self.error(f"expected a statement, found {t.text!r}")

    def declaration(self) -> Decl:
        start = self.cur
        detail, type_ = self.typespec()
        if type_ == "void":
            self.error("a variable cannot be void", start)
        out = []
        while True:
            name = self.ident()
            if self.at("["):
                self.error("arrays are not in the emitted subset")
            init = self.expression() if self.accept("=") else None
            out.append(VarDecl(name, type_, name.text, init, detail))
            if not self.accept(","):
                break
        self.expect(";")
        return Decl(start, out)

    # -- relations (conditions) -------------------------------------------------
    def condition(self):
        self.expect("(")
        cond = self.relation_or_expression()
        self.expect(")")
        return cond

    def relation_or_expression(self):
        save = self.i
        try:
            return self.relation()
        except RSLError:
            self.i = save
        return self.expression()

    def relation(self):
        left = self.rel_and()
        while self.at("||"):
            t = self.cur
            self.i += 1
            left = Logical(t, "||", left, self.rel_and())
        return left

    def rel_and(self):
        left = self.rel_not()
        while self.at("&&"):
            t = self.cur
            self.i += 1
            left = Logical(t, "&&", left, self.rel_not())
        return left

    def rel_not(self):
        t = self.cur
        if self.accept("!"):
            return Logical(t, "!", self.rel_not(), None)
        if self.at("("):
            save = self.i
            try:
                self.i += 1
                inner = self.relation()
                self.expect(")")
                if self.cur.kind == "op" and self.cur.text in _RELOPS:
                    raise RSLError("not a parenthesised relation")
                return inner
            except RSLError:
                self.i = save
        return self.relation_rest(self.additive())

    def relation_rest(self, left):
        """``left relop additive``: the comparison after its left operand."""
        op = self.cur
        if op.kind != "op" or op.text not in _RELOPS:
            self.error(f"expected a comparison, found {op.text!r}")
        self.i += 1
        right = self.additive()
        return Relation(op, op.text, left, right)

    def _logical_rest(self, left):
        """Continue a relation with ``&&``/``||`` (``&&`` binds tighter)."""
        while self.cur.kind == "op" and self.cur.text == "&&":
            t = self.cur
            self.i += 1
            left = Logical(t, "&&", left, self.rel_not())
        while self.cur.kind == "op" and self.cur.text == "||":
            t = self.cur
            self.i += 1
            left = Logical(t, "||", left, self.rel_and())
        return left

    # -- expressions ---------------------------------------------------------------
    def expression(self):
        """``relation ? expression : expression`` or an arithmetic expression (aqsl's grammar)."""
        if self.at("(") or self.at("!"):
            save = self.i
            try:
                cond = self.relation()
                if self.at("?"):
                    return self._ternary_rest(cond)
            except RSLError:
                pass
            self.i = save
        left = self.additive()
        if self.cur.kind == "op" and self.cur.text in _RELOPS:
            cond = self._logical_rest(self.relation_rest(left))
            if self.at("?"):
                return self._ternary_rest(cond)
            self.error("a comparison is only allowed in a condition or before '?'", cond.tok)
        if self.cur.kind == "op" and self.cur.text in ("&&", "||"):
            self.error(f"{self.cur.text!r} is only allowed between comparisons")
        if self.at("?"):
            self.error("'?' needs a comparison before it")
        return left

    def _ternary_rest(self, cond):
        t = self.expect("?")
        a = self.expression()
        self.expect(":")
        b = self.expression()
        return Ternary(t, cond, a, b)

    def additive(self):
        left = self.cross()
        while self.cur.kind == "op" and self.cur.text in ("+", "-"):
            t = self.cur
            self.i += 1
            left = Binary(t, t.text, left, self.cross())
        return left

    def cross(self):
        left = self.multiplicative()
        while self.at("^"):
            t = self.cur
            self.i += 1
            left = Binary(t, "^", left, self.multiplicative())
        return left

    def multiplicative(self):
        left = self.dot()
        while self.cur.kind == "op" and self.cur.text in ("*", "/"):
            t = self.cur
            self.i += 1
            left = Binary(t, t.text, left, self.dot())
        return left

    def dot(self):
        left = self.unary()
        while self.at("."):
            t = self.cur
            self.i += 1
            left = Binary(t, ".", left, self.unary())
        return left

    def unary(self):
        t = self.cur
        if t.kind == "op" and t.text == "-":
            self.i += 1
            return Unary(t, "-", self.unary())
        if t.kind == "op" and t.text in ("+", "!"):
            self.error(f"unary {t.text!r} is not RSL here")
        if self.is_type():
            self.i += 1
            if t.text == "void":
                self.error("cannot cast to void", t)
            space = None
            if self.cur.kind == "string":
                space = self.cur.text[1:-1]
                self.i += 1
            return Cast(t, t.text, space, self.unary())
        return self.primary()

    def primary(self):
        t = self.cur
        if t.kind == "number":
            self.i += 1
            return Number(t, t.text)
        if t.kind == "string":
            self.i += 1
            return String(t, _unescape(t.text[1:-1]))
        if t.kind == "ident":
            if t.text == "texture" and self.peek().text == "(":
                return self.texture_call()
            if t.text in KEYWORDS:
                self.error(f"unexpected keyword {t.text!r}")
            nxt = self.peek().text
            if nxt == "(":
                return self.call()
            if nxt in ("=", "+=", "-=", "*=", "/="):
                return self.assignment()
            self.i += 1
            return Var(t, t.text)
        if self.at("("):
            self.i += 1
            first = self.expression()
            if self.accept(","):
                second = self.expression()
                self.expect(",")
                third = self.expression()
                self.expect(")")
                return Triple(t, [first, second, third])
            self.expect(")")
            return first
        self.error(f"expected an expression, found {t.text!r}")

    def call(self) -> Call:
        name = self.ident()
        self.expect("(")
        args = []
        if not self.at(")"):
            while True:
                args.append(self.expression())
                if not self.accept(","):
                    break
        self.expect(")")
        return Call(name, name.text, args)

    def texture_call(self) -> Call:
        """``texture(map[channel], s, t, …)``: a Call "texture" whose second argument is the
        channel (0 without ``[…]``)."""
        name = self.cur
        self.i += 1
        self.expect("(")
        args = [self.expression()]
        if self.accept("["):
            args.append(self.expression())
            self.expect("]")
        else:
            args.append(Number(name, "0"))
        while self.accept(","):
            args.append(self.expression())
        self.expect(")")
        return Call(name, "texture", args)

    def assignment(self) -> AssignExpr:
        name = self.ident()
        op = self.cur
        self.i += 1
        return AssignExpr(name, name.text, op.text, self.expression())


def _unescape(s: str) -> str:
    return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), s)


# ==========================================================================
# Checker
# ==========================================================================

TRIPLE_TYPES = ("point", "vector", "normal")
POLY = "poly"          # a context-typed builtin result (noise): float, color or a triple
TUPLE = "triple"       # an untyped (a, b, c): becomes a color or a point/vector/normal

#: Shader globals of a surface shader (RI spec 3.2 / Aqsis): name -> (type, writable).
SURFACE_GLOBALS = {
    "P": ("point", True), "N": ("normal", True), "Ng": ("normal", False), "I": ("vector", False),
    "E": ("point", False), "Cs": ("color", False), "Os": ("color", False),
    "Ci": ("color", True), "Oi": ("color", True), "s": ("float", False), "t": ("float", False),
    "u": ("float", False), "v": ("float", False), "du": ("float", False), "dv": ("float", False),
    "dPdu": ("vector", False), "dPdv": ("vector", False), "ncomps": ("float", False),
    "time": ("float", False), "dtime": ("float", False), "PI": ("float", False),
}

# Built-in functions: name -> list of (return type, parameter types, extra args allowed).
# "same" as a return type means "the type of the first argument"; "t" a parameter
# accepting any point/vector/normal. Taken from Aqsis 1.8's funcdef.cpp.
_T = "t"
BUILTINS = {
    "noise": [(POLY, ["float"], False), (POLY, ["float", "float"], False), (POLY, [_T], False),
              (POLY, [_T, "float"], False)],
    "cellnoise": [(POLY, ["float"], False), (POLY, [_T], False)],
    # texture(map[channel], s, t) or the four corners s1, t1, … s4, t4 (channel first here)
    "texture": [(POLY, ["string", "float", "float", "float"], False),
                (POLY, ["string", "float"] + ["float"] * 8, False)],
    "abs": [("float", ["float"], False)],
    "sign": [("float", ["float"], False)],
    "floor": [("float", ["float"], False)], "ceil": [("float", ["float"], False)],
    "round": [("float", ["float"], False)],
    "sqrt": [("float", ["float"], False)], "inversesqrt": [("float", ["float"], False)],
    "exp": [("float", ["float"], False)], "log": [("float", ["float"], False),
                                                  ("float", ["float", "float"], False)],
    "pow": [("float", ["float", "float"], False)], "mod": [("float", ["float", "float"], False)],
    "sin": [("float", ["float"], False)], "cos": [("float", ["float"], False)],
    "tan": [("float", ["float"], False)], "asin": [("float", ["float"], False)],
    "acos": [("float", ["float"], False)],
    "atan": [("float", ["float"], False), ("float", ["float", "float"], False)],
    "radians": [("float", ["float"], False)], "degrees": [("float", ["float"], False)],
    "min": [("float", ["float", "float"], True), ("color", ["color", "color"], True),
            ("same", [_T, _T], True)],
    "max": [("float", ["float", "float"], True), ("color", ["color", "color"], True),
            ("same", [_T, _T], True)],
    "clamp": [("float", ["float", "float", "float"], False),
              ("color", ["color", "color", "color"], False), ("same", [_T, _T, _T], False)],
    "step": [("float", ["float", "float"], False)],
    "smoothstep": [("float", ["float", "float", "float"], False)],
    "mix": [("float", ["float", "float", "float"], False), ("color", ["color", "color", "float"], False),
            ("color", ["color", "color", "color"], False), ("same", [_T, _T, "float"], False)],
    "xcomp": [("float", [_T], False)], "ycomp": [("float", [_T], False)],
    "zcomp": [("float", [_T], False)], "comp": [("float", ["color", "float"], False)],
    "length": [("float", [_T], False)], "distance": [("float", [_T, _T], False)],
    "area": [("float", [_T], False)], "depth": [("float", [_T], False)],
    "normalize": [("same", [_T], False)],
    "faceforward": [("same", [_T, _T], False), ("same", [_T, _T, _T], False)],
    "reflect": [("vector", [_T, _T], False)], "refract": [("vector", [_T, _T, "float"], False)],
    "calculatenormal": [("normal", [_T], False)],
    "transform": [("point", ["string", _T], False), ("point", ["string", "string", _T], False)],
    "vtransform": [("vector", ["string", _T], False), ("vector", ["string", "string", _T], False)],
    "ntransform": [("normal", ["string", _T], False), ("normal", ["string", "string", _T], False)],
    "ctransform": [("color", ["string", "color"], False),
                   ("color", ["string", "string", "color"], False)],
    "ambient": [("color", [], False)],
    "diffuse": [("color", [_T], False)],
    "specular": [("color", [_T, _T, "float"], False)],
    "phong": [("color", [_T, _T, "float"], False)],
    "Du": [("same", ["float"], False), ("same", ["color"], False), ("same", [_T], False)],
    "Dv": [("same", ["float"], False), ("same", ["color"], False), ("same", [_T], False)],
    "random": [(POLY, [], False)],
    "printf": [("void", ["string"], True)],
}


def can_convert(src: str, dst: str) -> bool:
    """Whether a value of type ``src`` may initialise/assign/pass as ``dst`` (strict RSL)."""
    if dst == _T:
        return src in TRIPLE_TYPES or src in ("float", POLY, TUPLE)
    if src == dst:
        return True
    if src == POLY:
        return dst in ("float", "color") + TRIPLE_TYPES
    if src == TUPLE:
        return dst in ("color",) + TRIPLE_TYPES
    if src == "float":
        return dst in ("color", "matrix") + TRIPLE_TYPES
    if src in TRIPLE_TYPES and dst in TRIPLE_TYPES:
        return True
    return False


@dataclass
class ShaderParam:
    type: str
    name: str
    value: object        # np.float32, tuple of np.float32, or str
    detail: str | None


@dataclass
class CheckedProgram:
    program: Program
    shader: ShaderDef | None
    parameters: dict            # name -> ShaderParam (declaration order)
    functions: dict             # name -> FunctionDef (definition order)
    calls: list                 # (caller: str, callee: str, is_builtin: bool)
    reads: list                 # (scope: str, variable: str)
    assigned_globals: set
    defines: dict               # name -> Macro
    files: list                 # files read, in order

    def called(self, name: str) -> int:
        """How many call sites call ``name``."""
        return sum(1 for _, callee, _ in self.calls if callee == name)

    def calls_in(self, function: str) -> list:
        return [callee for caller, callee, _ in self.calls if caller == function]


class _Scope:
    def __init__(self, parent=None, terminal=False):
        self.parent = parent
        self.names = {}
        self.terminal = terminal

    def lookup(self, name):
        s = self
        while s is not None:
            if name in s.names:
                return s.names[name]
            s = s.parent
        return None


class Checker:
    def __init__(self, program: Program):
        self.program = program
        self.functions: dict[str, FunctionDef] = {}
        self.calls = []
        self.reads = []
        self.assigned_globals = set()
        self.shader = None
        self.parameters = {}
        self.globals = _Scope()
        for name, (type_, writable) in SURFACE_GLOBALS.items():
            self.globals.names[name] = ("global", type_, writable)
        self.where = ""
        self.func = None
        self.returns = 0

    def error(self, message, node):
        tok = node.tok if isinstance(node, Node) else node
        raise RSLError(message, tok.file, tok.line)

    # -- definitions -----------------------------------------------------------
    def run(self):
        for d in self.program.definitions:
            if isinstance(d, ShaderDef):
                if self.shader is not None:
                    self.error("a second shader in one file", d)
                self.check_shader(d)
            else:
                self.check_function(d, self.globals)
        if self.shader is None:
            raise RSLError("no shader defined", "<input>", 0)
        return self

    def _declare(self, scope, decl: VarDecl, kind):
        name = decl.name
        if name in BUILTINS or name in self.functions:
            self.error(f"variable {name!r} shadows a function", decl)
        if name in SURFACE_GLOBALS:
            self.error(f"variable {name!r} shadows a shader global", decl)
        if name in scope.names:
            self.error(f"{name!r} is declared twice in the same scope", decl)
        scope.names[name] = (kind, decl.type, True)

    def check_function(self, f: FunctionDef, outer_scope):
        if f.name in self.functions:
            self.error(f"function {f.name!r} defined twice", f)
        if f.name in BUILTINS:
            self.error(f"function {f.name!r} redefines a built-in", f)
        if f.name in SURFACE_GLOBALS:
            self.error(f"function {f.name!r} shadows a shader global", f)
        scope = _Scope(self.globals, terminal=True)   # aqsl: a function sees globals only
        for p in f.params:
            if p.init is not None:
                self.error("function parameters cannot have defaults", p)
            self._declare(scope, p, "param")
        saved = (self.where, self.func, self.returns)
        self.where, self.func, self.returns = f.name, f, 0
        self.functions[f.name] = f          # recursion is caught below (not RSL)
        self.block(f.body, scope)
        if f.return_type != "void" and self.returns != 1:
            self.error(f"function {f.name!r} must have exactly one return (aqsl), has {self.returns}", f)
        if f.return_type == "void" and self.returns:
            self.error(f"void function {f.name!r} cannot return a value", f)
        self.where, self.func, self.returns = saved

    def check_shader(self, s: ShaderDef):
        if s.kind not in ("surface", "volume"):      # volume: the effects' haze (atmosphere)
            self.error(f"only a surface or volume shader is expected, found {s.kind}", s)
        self.shader = s
        scope = _Scope(self.globals)
        for p in s.params:
            value = constant_value(p.init, self)
            t = self.expr(p.init, scope)
            if not can_convert(t, p.type):
                self.error(f"default of {p.name!r} is {t}, not {p.type}", p)
            self._declare(scope, p, "param")
            self.parameters[p.name] = ShaderParam(p.type, p.name, _coerce(value, p.type, p, self),
                                                  p.detail)
        self.where, self.func = s.name, None
        self.block(s.body, _Scope(scope))
        for name in ("Ci", "Oi"):
            if name not in self.assigned_globals:
                self.error(f"the surface shader never sets {name}", s)

    # -- statements --------------------------------------------------------------
    def block(self, b: Block, scope):
        inner = _Scope(scope)
        for st in b.body:
            self.statement(st, inner)

    def statement(self, st, scope):
        if isinstance(st, Block):
            self.block(st, scope)
        elif isinstance(st, Decl):
            for d in st.vars:
                if d.init is not None:
                    t = self.expr(d.init, scope)
                    if not can_convert(t, d.type):
                        self.error(f"cannot initialise {d.type} {d.name!r} with a {t}", d)
                self._declare(scope, d, "local")
        elif isinstance(st, ExprStmt):
            self.expr(st.expr, scope, statement=True)
        elif isinstance(st, If):
            self.cond(st.cond, scope)
            self.statement(st.then, _Scope(scope))
            if st.otherwise is not None:
                self.statement(st.otherwise, _Scope(scope))
        elif isinstance(st, While):
            self.cond(st.cond, scope)
            self.statement(st.body, _Scope(scope))
        elif isinstance(st, For):
            for part in (st.init, st.step):
                if not isinstance(part, AssignExpr):
                    self.error("a for loop's first and third parts must be assignments", st)
            self.expr(st.init, scope)
            self.cond(st.cond, scope)
            self.expr(st.step, scope)
            self.statement(st.body, _Scope(scope))
        elif isinstance(st, Return):
            if self.func is None:
                self.error("return outside a function", st)
            t = self.expr(st.value, scope)
            if not can_convert(t, self.func.return_type):
                self.error(f"return of a {t} from {self.func.return_type} function "
                           f"{self.func.name!r}", st)
            self.returns += 1
        elif isinstance(st, LoopMod):
            pass
        elif isinstance(st, FunctionDef):
            self.check_function(st, scope)
        else:   # pragma: no cover
            self.error(f"unknown statement {type(st).__name__}", st)

    def cond(self, c, scope):
        if isinstance(c, (Relation, Logical)):
            self.relation(c, scope)
        else:
            t = self.expr(c, scope)
            if t not in ("float", POLY):
                self.error(f"a condition must be a comparison or a float, not a {t}", c)

    def relation(self, r, scope):
        if isinstance(r, Logical):
            self.relation(r.left, scope)
            if r.right is not None:
                self.relation(r.right, scope)
            return
        if not isinstance(r, Relation):
            self.error("expected a comparison", r)
        a = self.expr(r.left, scope)
        b = self.expr(r.right, scope)
        if r.op in ("<", "<=", ">", ">="):
            if not (can_convert(a, "float") and can_convert(b, "float")):
                self.error(f"cannot order {a} and {b}", r)
        elif not (can_convert(a, b) or can_convert(b, a)):
            self.error(f"cannot compare {a} with {b}", r)

    # -- expressions ---------------------------------------------------------------
    def lookup_var(self, name, node, scope):
        entry = scope.lookup(name)
        if entry is None:
            if name in self.functions or name in BUILTINS:
                self.error(f"function {name!r} used as a variable", node)
            self.error(f"variable {name!r} is not declared", node)
        return entry

    def expr(self, e, scope, statement=False) -> str:
        if isinstance(e, Number):
            return "float"
        if isinstance(e, String):
            return "string"
        if isinstance(e, Var):
            kind, type_, _ = self.lookup_var(e.name, e, scope)
            self.reads.append((self.where, e.name))
            return type_
        if isinstance(e, AssignExpr):
            kind, type_, writable = self.lookup_var(e.name, e, scope)
            if not writable:
                self.error(f"{e.name!r} is read-only in a surface shader", e)
            if kind == "global":
                self.assigned_globals.add(e.name)
            t = self.expr(e.value, scope)
            if e.op != "=":
                t = self.arith(e.op[0], type_, t, e)
            if not can_convert(t, type_):
                self.error(f"cannot assign a {t} to {type_} {e.name!r}", e)
            return type_
        if isinstance(e, Call):
            return self.call(e, scope, statement)
        if isinstance(e, Cast):
            t = self.expr(e.operand, scope)
            if e.space is not None and e.type not in ("color",) + TRIPLE_TYPES + ("matrix",):
                self.error(f"a {e.type} has no coordinate space", e)
            if not (can_convert(t, e.type) or (t in TRIPLE_TYPES + ("color", TUPLE) and
                                               e.type in TRIPLE_TYPES + ("color",))):
                self.error(f"cannot cast a {t} to {e.type}", e)
            return e.type
        if isinstance(e, Triple):
            for item in e.items:
                t = self.expr(item, scope)
                if not can_convert(t, "float"):
                    self.error(f"a triple's components must be floats, found {t}", item)
            return TUPLE         # an untyped triple; a cast or the context gives it its type
        if isinstance(e, Unary):
            t = self.expr(e.operand, scope)
            if t in ("string", "void"):
                self.error(f"cannot negate a {t}", e)
            return t
        if isinstance(e, Binary):
            a = self.expr(e.left, scope)
            b = self.expr(e.right, scope)
            return self.arith(e.op, a, b, e)
        if isinstance(e, Ternary):
            self.relation(e.cond, scope)
            a = self.expr(e.a, scope)
            b = self.expr(e.b, scope)
            if can_convert(b, a):
                return a
            if can_convert(a, b):
                return b
            self.error(f"the two branches of ?: are {a} and {b}", e)
        if isinstance(e, (Relation, Logical)):
            self.error("a comparison is only allowed in a condition or before '?'", e)
        self.error(f"unexpected expression {type(e).__name__}", e)   # pragma: no cover

    def arith(self, op, a, b, node) -> str:
        a = "float" if a == POLY else a
        b = "float" if b == POLY else b
        if a == TUPLE:
            a = b if b != "float" else "point"
        if b == TUPLE:
            b = a if a != "float" else "point"
        for t in (a, b):
            if t in ("string", "void", "matrix"):
                self.error(f"cannot use a {t} in arithmetic ({op})", node)
        if op == ".":
            if a in TRIPLE_TYPES and b in TRIPLE_TYPES:
                return "float"
            self.error(f"'.' (dot product) needs two points/vectors/normals, got {a} and {b}", node)
        if op == "^":
            if a in TRIPLE_TYPES and b in TRIPLE_TYPES:
                return a if a == "point" else b
            self.error(f"'^' (cross product) needs two points/vectors/normals, got {a} and {b}", node)
        if a == "float":
            return b
        if b == "float":
            return a
        if a == b:
            return a
        if a in TRIPLE_TYPES and b in TRIPLE_TYPES:
            return a if a == "point" else b        # aqsl's CqParseNodeMathOp::ResType
        self.error(f"cannot combine a {a} and a {b} with {op!r}", node)

    def call(self, e: Call, scope, statement) -> str:
        args = [self.expr(a, scope) for a in e.args]
        if e.name in self.functions:
            f = self.functions[e.name]
            if f is self.func:
                self.error(f"{e.name!r} calls itself (RSL functions are inlined)", e)
            self.calls.append((self.where, e.name, False))
            if len(args) != len(f.params):
                self.error(f"{e.name}() takes {len(f.params)} arguments, {len(args)} given", e)
            for k, (t, p) in enumerate(zip(args, f.params)):
                if not can_convert(t, p.type):
                    self.error(f"{e.name}() argument {k + 1} ({p.name}) must be {p.type}, not {t}", e)
                if p.output and not isinstance(e.args[k], Var):
                    self.error(f"{e.name}() argument {k + 1} is an output: pass a variable", e)
            return f.return_type
        if e.name in BUILTINS:
            self.calls.append((self.where, e.name, True))
            for ret, params, extra in BUILTINS[e.name]:
                if len(args) != len(params) and not (extra and len(args) >= len(params)):
                    continue
                if all(can_convert(t, p) for t, p in zip(args, params)):
                    if ret == "same":
                        return args[0] if args[0] != POLY else "float"
                    return ret
            self.error(f"no built-in {e.name}() takes ({', '.join(args)})", e)
        for d in self.program.definitions:
            if isinstance(d, FunctionDef) and d.name == e.name:
                self.error(f"function {e.name!r} is called before it is defined "
                           f"(defined at {d.tok.file}:{d.tok.line})", e)
        self.error(f"unknown function {e.name!r} (neither defined nor an RSL built-in)", e)


def constant_value(e, checker=None):
    """Value of a constant expression: float32, tuple of float32, or str. Raises RSLError."""
    def fail(node, what):
        raise RSLError(f"not a constant expression: {what}", node.tok.file, node.tok.line)

    if isinstance(e, Number):
        return _F32(float(e.text))           # aqsl: atof, then TqFloat
    if isinstance(e, String):
        return e.value
    if isinstance(e, Unary) and e.op == "-":
        v = constant_value(e.operand)
        if isinstance(v, tuple):
            return tuple(-x for x in v)
        if isinstance(v, str):
            fail(e, "negated string")
        return -v
    if isinstance(e, Triple):
        vals = [constant_value(x) for x in e.items]
        if any(not isinstance(v, np.floating) for v in vals):
            fail(e, "triple of non-floats")
        return tuple(vals)
    if isinstance(e, Cast) and e.space is None:
        v = constant_value(e.operand)
        if e.type == "float":
            return v
        if isinstance(v, np.floating):
            return (v, v, v)
        return v
    fail(e, type(e).__name__)


def _coerce(value, type_, node, checker):
    if type_ == "float":
        if not isinstance(value, np.floating):
            checker.error(f"float parameter {node.name!r} has a non-float default", node)
        return value
    if type_ == "string":
        if not isinstance(value, str):
            checker.error(f"string parameter {node.name!r} has a non-string default", node)
        return value
    if isinstance(value, np.floating):
        return (value, value, value)
    if not isinstance(value, tuple) or len(value) != 3:
        checker.error(f"{type_} parameter {node.name!r} needs a triple default", node)
    return value


# ==========================================================================
# Entry points
# ==========================================================================

def parse_tokens(tokens) -> Program:
    return Parser(tokens).parse()


def check_source(text: str, files=None, name="<input>") -> CheckedProgram:
    """Preprocess (``files``: a virtual folder for ``#include``), parse and check RSL text."""
    pp = Preprocessor(files=dict(files or {}))
    tokens = pp.run_text(text, name)
    program = parse_tokens(tokens)
    c = Checker(program).run()
    return CheckedProgram(program, c.shader, c.parameters, c.functions, c.calls, c.reads,
                          c.assigned_globals, pp.defines, pp.included)


def check_shader_file(path, include_dirs=()) -> CheckedProgram:
    """Preprocess, parse and check a ``.sl`` file; includes resolve relative to its folder."""
    path = pathlib.Path(path)
    pp = Preprocessor(include_dirs=[path.parent, *include_dirs])
    tokens = pp.run_file(path)
    program = parse_tokens(tokens)
    c = Checker(program).run()
    return CheckedProgram(program, c.shader, c.parameters, c.functions, c.calls, c.reads,
                          c.assigned_globals, pp.defines, pp.included)


def define_value(defines: dict, name: str):
    """A ``#define``'s value as a constant (float32, tuple of float32 or str)."""
    if name not in defines:
        raise KeyError(name)
    macro = defines[name]
    parser = Parser(list(macro.tokens))
    expr = parser.expression()
    if parser.cur.kind != "eof":
        raise RSLError(f"macro {name} is not one expression", macro.file, macro.line)
    return constant_value(expr)


# ==========================================================================
# RIB
# ==========================================================================

@dataclass
class RIBRequest:
    name: str
    args: list           # positional values: float, str, or np.ndarray / list (arrays)
    params: dict         # parameter list: name (as written) -> value list / array
    line: int

    def param(self, name):
        for key, value in self.params.items():
            if key == name or key.split()[-1] == name:
                return value
        raise KeyError(name)


_RIB_TOKEN = re.compile(
    r"(?P<ws>\s+)|(?P<comment>#[^\n]*)"
    r'|(?P<string>"(?:\\[0-7]{1,3}|\\.|[^\\"\n])*")'
    r"|(?P<open>\[)|(?P<close>\])"
    r"|(?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(?![A-Za-z_])"
    r"|(?P<request>[A-Za-z][A-Za-z0-9_]*)"
)
_NUMBERS_ONLY = re.compile(r"[\s0-9eE+\-.]*")


def rib_unescape(body: str) -> str:
    """Decode a RIB string body (``\\n``, ``\\t``, ``\\\\``, ``\\"``, octal ``\\ddd`` of UTF-8 bytes)."""
    out = bytearray()
    i = 0
    while i < len(body):
        ch = body[i]
        if ch == "\\":
            m = re.match(r"[0-7]{1,3}", body[i + 1:])
            if m:
                out.append(int(m.group(), 8))
                i += 1 + len(m.group())
                continue
            nxt = body[i + 1]
            out += {"n": b"\n", "t": b"\t", "r": b"\r"}.get(nxt, nxt.encode())
            i += 2
            continue
        out += ch.encode("utf-8")
        i += 1
    return out.decode("utf-8")


def tokenize_rib(text: str):
    """Yield (kind, value, line): request, string, number, array (np.ndarray or list)."""
    pos = 0
    line = 1
    n = len(text)
    while pos < n:
        m = _RIB_TOKEN.match(text, pos)
        if m is None:
            if text[pos] == '"':
                raise RIBError("unterminated string", line)
            raise RIBError(f"unexpected character {text[pos]!r}", line)
        kind = m.lastgroup
        tok = m.group()
        if kind == "open":
            end = text.find("]", m.end())
            if end < 0:
                raise RIBError("'[' without ']'", line)
            body = text[m.end():end]
            if _NUMBERS_ONLY.fullmatch(body):       # fast path: a numeric array
                parts = body.split()
                try:
                    arr = np.array(parts, dtype=np.float64)
                except ValueError:
                    raise RIBError("malformed number in an array", line) from None
                if not np.all(np.isfinite(arr)):
                    raise RIBError("non-finite number in an array", line)
                yield "array", arr, line
            else:                                   # strings (or mixed): tokenise the body
                items = []
                for k, v, _ in tokenize_rib(body):
                    if k not in ("string", "number"):
                        raise RIBError(f"unexpected {k} inside an array", line)
                    items.append(v)
                kinds = {type(v) for v in items}
                if len(kinds) > 1:
                    raise RIBError("an array mixes strings and numbers", line)
                yield "array", items, line
            line += text.count("\n", pos, end + 1)
            pos = end + 1
            continue
        if kind == "close":
            raise RIBError("']' without '['", line)
        if kind == "string":
            yield "string", rib_unescape(tok[1:-1]), line
        elif kind == "number":
            v = float(tok)
            yield "number", v, line
        elif kind == "request":
            yield "request", tok, line
        line += tok.count("\n")
        pos = m.end()


# Positional signatures: s string, i integer, f float, a array (or single number), x string-or-array
_RIB_SIGNATURES = {
    "Option": "s", "Attribute": "s", "Format": "iif", "PixelSamples": "ff", "Exposure": "ff",
    "Display": "sss", "Projection": "s", "Clipping": "ff", "Transform": "a", "ConcatTransform": "a",
    "WorldBegin": "", "WorldEnd": "", "AttributeBegin": "", "AttributeEnd": "",
    "TransformBegin": "", "TransformEnd": "", "FrameBegin": "i", "FrameEnd": "",
    "LightSource": "si", "Surface": "s", "Basis": "xixi", "PatchMesh": "sisis",
    "ShadingRate": "f", "ShadingInterpolation": "s", "Sides": "i", "Color": "a", "Opacity": "a",
    "Atmosphere": "s", "Polygon": "",
    "PixelFilter": "sff", "Hider": "s", "Quantize": "sffff", "ScreenWindow": "ffff",
    "MakeShadow": "ss", "MakeTexture": "sssssff", "Imager": "s", "Declare": "ss", "Patch": "s",
    "PointsPolygons": "aa",
}
_RIB_PARAMS = {"Option", "Attribute", "Display", "Projection", "LightSource", "Surface", "PatchMesh",
               "Atmosphere", "Polygon", "Hider", "MakeShadow", "MakeTexture", "Imager", "Patch",
               "PointsPolygons"}
_RIB_OUTSIDE_WORLD = {"Format", "PixelSamples", "Exposure", "Display", "Projection", "Clipping",
                      "FrameBegin", "FrameEnd", "PixelFilter", "Hider", "Quantize", "ScreenWindow",
                      "MakeShadow", "MakeTexture", "Imager"}
_RIB_INSIDE_WORLD = {"LightSource", "Surface", "Basis", "PatchMesh", "Attribute",
                     "Sides", "Color", "Opacity", "AttributeBegin", "AttributeEnd", "Atmosphere",
                     "Polygon", "Patch", "PointsPolygons"}
_RIB_BLOCKS = {"WorldBegin": "WorldEnd", "AttributeBegin": "AttributeEnd",
               "TransformBegin": "TransformEnd", "FrameBegin": "FrameEnd"}
_RIB_TYPE_SIZE = {"float": 1, "integer": 1, "int": 1, "string": 1, "color": 3, "point": 3,
                  "vector": 3, "normal": 3, "matrix": 16, "hpoint": 4, "float[4]": 4}
#: Predeclared parameter names (RI spec) and their types.
_RIB_PREDECLARED = {"P": "point", "fov": "float", "intensity": "float", "lightcolor": "color",
                    "from": "point", "to": "point", "shader": "string", "Cs": "color",
                    "Os": "color", "N": "normal", "depthfilter": "string",
                    "quantize": "float[4]"}      # Display's zero, one, min, max (Aqsis)


@dataclass
class RIBDocument:
    requests: list

    def find(self, name) -> list:
        return [r for r in self.requests if r.name == name]

    def one(self, name) -> RIBRequest:
        found = self.find(name)
        if len(found) != 1:
            raise AssertionError(f"expected one {name}, found {len(found)}")
        return found[0]

    def picture(self) -> "RIBDocument":
        """The requests of the last frame (the picture; a shadow-map frame may come first), or
        the whole document when it has no frames."""
        starts = [k for k, r in enumerate(self.requests) if r.name == "FrameBegin"]
        return RIBDocument(self.requests[starts[-1]:]) if starts else self

    def control_grid(self) -> np.ndarray:
        """The terrain's control points (rows, cols, 3) reassembled from the picture's
        ``PatchMesh`` tiles (which share their 3 border rows/columns); a grid cell no tile
        covers is NaN. Single ``Patch`` requests are not included."""
        tiles = []
        for r in self.picture().find("PatchMesh"):
            _, nu, _, nv, _ = r.args
            tiles.append(np.asarray(r.param("P"), dtype=np.float64).reshape(int(nv), int(nu), 3))
        if not tiles:
            raise AssertionError("no PatchMesh")
        xs = np.unique(np.concatenate([t[0, :, 0] for t in tiles]))
        ys = np.unique(np.concatenate([t[:, 0, 1] for t in tiles]))
        grid = np.full((len(ys), len(xs), 3), np.nan)
        for t in tiles:
            j0 = int(np.searchsorted(xs, t[0, 0, 0]))
            i0 = int(np.searchsorted(ys, t[0, 0, 1]))
            grid[i0:i0 + t.shape[0], j0:j0 + t.shape[1]] = t
        return grid


def _param_type(key: str, line: int):
    parts = key.split()
    if len(parts) == 2:
        type_, name = parts
        if type_ not in _RIB_TYPE_SIZE:
            raise RIBError(f"unknown parameter type in {key!r}", line)
        return type_, name
    if len(parts) == 1 and parts[0] in _RIB_PREDECLARED:
        return _RIB_PREDECLARED[parts[0]], parts[0]
    raise RIBError(f"parameter {key!r} is neither declared inline nor predeclared", line)


def parse_rib(text: str) -> RIBDocument:
    """Parse and check RIB text (see module docstring). Raises RIBError."""
    tokens = list(tokenize_rib(text))
    requests = []
    i = 0
    while i < len(tokens):
        kind, value, line = tokens[i]
        if kind != "request":
            raise RIBError(f"expected a request, found {kind} {value!r}", line)
        if value not in _RIB_SIGNATURES:
            raise RIBError(f"unknown request {value!r}", line)
        name = value
        i += 1
        args = []
        for code in _RIB_SIGNATURES[name]:
            if i >= len(tokens) or tokens[i][0] == "request":
                raise RIBError(f"{name}: too few arguments", line)
            k, v, _ = tokens[i]
            if code == "s" and k != "string":
                raise RIBError(f"{name}: expected a string, found {k}", line)
            if code in "if" and k != "number":
                raise RIBError(f"{name}: expected a number, found {k}", line)
            if code == "i" and not float(v).is_integer():
                raise RIBError(f"{name}: expected an integer, found {v!r}", line)
            if code == "a" and k not in ("array", "number"):
                raise RIBError(f"{name}: expected an array, found {k}", line)
            if code == "x" and k not in ("string", "array"):
                raise RIBError(f"{name}: expected a basis name or matrix, found {k}", line)
            args.append(v)
            i += 1
        params = {}
        if name in _RIB_PARAMS:
            while i < len(tokens) and tokens[i][0] != "request":
                k, key, pline = tokens[i]
                if k != "string":
                    raise RIBError(f"{name}: expected a parameter name, found {k} {key!r}", pline)
                if i + 1 >= len(tokens) or tokens[i + 1][0] == "request":
                    raise RIBError(f"{name}: parameter {key!r} has no value", pline)
                vk, val, _ = tokens[i + 1]
                if vk == "number":
                    val = np.array([val])
                elif vk == "string":
                    val = [val]
                type_, pname = _param_type(key, pline) if name != "Option" else ("string", key)
                size = _RIB_TYPE_SIZE[type_]
                count = len(val)
                is_string = isinstance(val, list) and (not val or isinstance(val[0], str))
                if (type_ == "string") != is_string:
                    raise RIBError(f"{name}: parameter {key!r} of type {type_} has "
                                   f"{'string' if is_string else 'numeric'} values", pline)
                if name == "PatchMesh" and pname == "P":
                    nu, nv = int(args[1]), int(args[3])
                    if count != nu * nv * 3:
                        raise RIBError(f"PatchMesh {nu}x{nv} needs {nu * nv * 3} floats for P, "
                                       f"found {count}", pline)
                elif name == "Patch" and pname == "P":
                    want = {"bilinear": 12, "bicubic": 48}.get(args[0])
                    if want is None or count != want:
                        raise RIBError(f"Patch {args[0]!r} needs {want} floats for P, found {count}",
                                       pline)
                elif name == "PointsPolygons" and pname == "P":
                    nverts = np.atleast_1d(args[0]).astype(int)
                    idx = np.atleast_1d(args[1]).astype(int)
                    if count % 3 or len(idx) != nverts.sum() or (len(idx) and idx.max() >= count // 3):
                        raise RIBError(f"PointsPolygons: {len(idx)} indices for {nverts.sum()} "
                                       f"vertices and {count // 3} points", pline)
                elif name == "Polygon" and pname == "P":
                    if count % 3 or count < 9:
                        raise RIBError(f"Polygon needs at least 3 points (a multiple of 3 floats) "
                                       f"for P, found {count}", pline)
                elif count != size:
                    raise RIBError(f"{name}: parameter {key!r} ({type_}) needs {size} values, "
                                   f"found {count}", pline)
                if key in params:
                    raise RIBError(f"{name}: parameter {key!r} given twice", pline)
                params[key] = val
                i += 2
        elif i < len(tokens) and tokens[i][0] != "request":
            raise RIBError(f"{name}: too many arguments", line)
        requests.append(RIBRequest(name, args, params, line))
    _check_rib_structure(requests)
    return RIBDocument(requests)


def _check_rib_structure(requests):
    stack = []
    in_world = False
    worlds = 0
    for r in requests:
        if r.name in _RIB_BLOCKS:
            if r.name == "WorldBegin":
                if in_world:
                    raise RIBError("WorldBegin inside a world block", r.line)
                in_world = True
                worlds += 1
            stack.append((r.name, r.line))
        elif r.name in _RIB_BLOCKS.values():
            if not stack or _RIB_BLOCKS[stack[-1][0]] != r.name:
                opened = stack[-1][0] if stack else "nothing"
                raise RIBError(f"{r.name} does not close {opened}", r.line)
            stack.pop()
            if r.name == "WorldEnd":
                in_world = False
        if r.name in _RIB_OUTSIDE_WORLD and in_world:
            raise RIBError(f"{r.name} inside the world block", r.line)
        if r.name in _RIB_INSIDE_WORLD and not in_world:
            raise RIBError(f"{r.name} outside the world block", r.line)
        if r.name == "PatchMesh":
            kind, nu, uwrap, nv, vwrap = r.args
            if kind not in ("bilinear", "bicubic"):
                raise RIBError(f"PatchMesh type {kind!r}", r.line)
            for wrap in (uwrap, vwrap):
                if wrap not in ("periodic", "nonperiodic"):
                    raise RIBError(f"PatchMesh wrap {wrap!r}", r.line)
            if kind == "bicubic" and (nu < 4 or nv < 4):
                raise RIBError("a bicubic PatchMesh needs at least 4x4 control points", r.line)
            if "P" not in r.params and "point P" not in r.params:
                raise RIBError("PatchMesh without P", r.line)
        if r.name == "Transform":
            if len(np.atleast_1d(r.args[0])) != 16:
                raise RIBError("Transform needs 16 numbers", r.line)
    if stack:
        raise RIBError(f"{stack[-1][0]} is never closed", stack[-1][1])
    if worlds not in (1, 2):
        raise RIBError(f"expected one world block (two with a shadow-map frame), found {worlds}",
                       requests[-1].line if requests else 0)


def parse_rib_file(path) -> RIBDocument:
    return parse_rib(pathlib.Path(os.fspath(path)).read_text(encoding="ascii"))


# ==========================================================================
# Evaluator: run the checked RSL on numpy arrays (the test's stand-in for aqsis)
# ==========================================================================

class _Return(Exception):
    def __init__(self, value):
        self.value = value


@dataclass
class Val:
    """A shading value over N points: kind 'f' (float, shape S), 't' (triple, S+(3,)), 's' (string)."""

    kind: str
    data: object


def _f(x):
    return Val("f", np.asarray(x, dtype=_F32))


def _t(x):
    return Val("t", np.asarray(x, dtype=_F32))


def _forward_difference(p, axis):
    """P[i+1] − P[i] along ``axis``, P[i] − P[i−1] at the last index."""
    d = np.diff(p, axis=axis)
    last = np.take(d, [-1], axis=axis)
    return np.concatenate([d, last], axis=axis)


class Evaluator:
    """Evaluate a :class:`CheckedProgram`'s surface shader over arrays of shading points.

    All arithmetic is float32, like Aqsis. Spaces are taken as identical
    (``transform``/``ntransform`` return their argument): give P, N, Ng, I in
    the terrain's object space. Lights are plain data:

    * ``ambient``: RGB, what ``ambient()`` returns (an ambientlight's intensity × colour);
    * ``distant``: list of (unit direction *towards* the light, RGB intensity × colour),
      ``diffuse(N) = Σ Cl · max(0, N · L)``.

    ``noise`` is a callable on (..., 3) float32 points returning values in [0, 1];
    ``calculatenormal`` differentiates along the first two array axes (axis 1 = u,
    axis 0 = v) by forward differences, backward at the last sample — as Aqsis
    differentiates over a micropolygon grid (``SO_calculatenormal``: Du(P) × Dv(P),
    normalised).
    """

    def __init__(self, checked: CheckedProgram, noise, ambient=(0, 0, 0), distant=(), parameters=None,
                 textures=None):
        self.textures = dict(textures or {})
        """``{texture name: (rows, cols[, channels]) array}`` for ``texture()``."""
        self.checked = checked
        self.noise = noise
        self.ambient_rgb = np.asarray(ambient, dtype=_F32)
        self.distant = [(np.asarray(d, dtype=_F32), np.asarray(c, dtype=_F32)) for d, c in distant]
        self.parameters = dict(parameters or {})
        self.globals = {}

    # -- entry points ------------------------------------------------------------
    def shade(self, P, N, Ng=None, I=None, Os=(1, 1, 1)):
        """Run the shader; return (Ci, Oi) as float32 arrays (..., 3)."""
        P = np.asarray(P, dtype=_F32)
        N = np.asarray(N, dtype=_F32)
        Ng = N if Ng is None else np.asarray(Ng, dtype=_F32)
        I = (P - np.array([0, 0, 1e4], dtype=_F32)) if I is None else np.asarray(I, dtype=_F32)
        shape = P.shape[:-1]
        self.globals = {"P": _t(P), "N": _t(N), "Ng": _t(Ng), "I": _t(I),
                        "Os": _t(np.broadcast_to(np.asarray(Os, _F32), shape + (3,))),
                        "Cs": _t(np.ones(shape + (3,), _F32)),
                        "Ci": _t(np.zeros(shape + (3,), _F32)), "Oi": _t(np.zeros(shape + (3,), _F32)),
                        "PI": _f(np.pi)}
        # point shading: a micropolygon of no size (du = dv = 0), so Du()/Dv() are 0, as
        # Aqsis returns them where du is 0 (``derivU``'s undefined value)
        for name in ("u", "v", "du", "dv"):
            self.globals[name] = _f(np.zeros(shape, _F32))
        env = [dict()]
        for name, p in self.checked.parameters.items():
            value = self.parameters.get(name, p.value)
            env[0][name] = _t(value) if p.type in ("color",) + TRIPLE_TYPES else (
                Val("s", value) if p.type == "string" else _f(value))
        self.exec_block(self.checked.shader.body, env)
        return self.globals["Ci"].data, self.globals["Oi"].data

    def call(self, name, *args):
        """Call a user function with numpy (or Val) arguments; return the numpy result. Outside
        :meth:`shade` it is point shading too: u, v, du and dv are 0."""
        for g in ("u", "v", "du", "dv"):
            self.globals.setdefault(g, _f(np.float32(0)))
        vals = [a if isinstance(a, Val) else (Val("s", a) if isinstance(a, str) else
                                              (_t(a) if np.ndim(a) and np.shape(a)[-1] == 3 else _f(a)))
                for a in args]
        f = self.checked.functions[name]
        missing = f.params[len(vals):]               # trailing outputs the caller left out
        if any(not q.output for q in missing):
            raise RSLError(f"evaluator: {name}() needs {len(f.params)} arguments")
        vals += [_f(_F32(0)) for _ in missing]
        return self.call_user(f, vals).data

    # -- statements ---------------------------------------------------------------
    def lookup(self, name, env):
        for scope in reversed(env):
            if name in scope:
                return scope, scope[name]
        if name in self.globals:
            return self.globals, self.globals[name]
        raise RSLError(f"evaluator: unknown variable {name!r}")

    def exec_block(self, block, env):
        env.append({})
        try:
            for st in block.body:
                self.exec(st, env)
        finally:
            env.pop()

    def exec(self, st, env):
        if isinstance(st, Block):
            self.exec_block(st, env)
        elif isinstance(st, Decl):
            for d in st.vars:
                if d.init is None:
                    v = _t(np.zeros(3)) if d.type in ("color",) + TRIPLE_TYPES else _f(0)
                else:
                    v = self.convert(self.eval(d.init, env), d.type)
                env[-1][d.name] = v
        elif isinstance(st, ExprStmt):
            self.eval(st.expr, env)
        elif isinstance(st, For):
            self.eval(st.init, env)
            while self.uniform_cond(st.cond, env):
                self.exec(st.body, env)
                self.eval(st.step, env)
        elif isinstance(st, While):
            while self.uniform_cond(st.cond, env):
                self.exec(st.body, env)
        elif isinstance(st, If):
            if self.uniform_cond(st.cond, env):
                self.exec(st.then, env)
            elif st.otherwise is not None:
                self.exec(st.otherwise, env)
        elif isinstance(st, Return):
            raise _Return(self.eval(st.value, env))
        else:
            raise RSLError(f"evaluator: unsupported statement {type(st).__name__}")

    def uniform_cond(self, c, env) -> bool:
        v = self.relation(c, env)
        arr = np.asarray(v)
        if arr.ndim and not (np.all(arr) or not np.any(arr)):
            raise RSLError("evaluator: varying conditions are not supported")
        return bool(np.all(arr))

    def relation(self, r, env):
        if isinstance(r, Logical):
            a = self.relation(r.left, env)
            if r.op == "!":
                return np.logical_not(a)
            b = self.relation(r.right, env)
            return np.logical_and(a, b) if r.op == "&&" else np.logical_or(a, b)
        if isinstance(r, Relation):
            a = self.eval(r.left, env).data
            b = self.eval(r.right, env).data
            return {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
                    "==": np.equal, "!=": np.not_equal}[r.op](a, b)
        return self.eval(r, env).data != 0

    # -- expressions -----------------------------------------------------------------
    @staticmethod
    def convert(v: Val, type_: str) -> Val:
        if type_ in ("color",) + TRIPLE_TYPES and v.kind == "f":
            return _t(np.repeat(np.asarray(v.data)[..., None], 3, axis=-1))
        return v

    def eval(self, e, env) -> Val:
        if isinstance(e, Number):
            return _f(_F32(float(e.text)))
        if isinstance(e, String):
            return Val("s", e.value)
        if isinstance(e, Var):
            return self.lookup(e.name, env)[1]
        if isinstance(e, AssignExpr):
            scope, old = self.lookup(e.name, env)
            v = self.eval(e.value, env)
            if e.op != "=":
                v = self.arith(e.op[0], old, v)
            if old.kind == "t":
                v = self.convert(v, "color")
            scope[e.name] = v
            return v
        if isinstance(e, Triple):
            items = [np.asarray(self.eval(x, env).data, _F32) for x in e.items]
            items = np.broadcast_arrays(*items)
            return _t(np.stack(items, axis=-1))
        if isinstance(e, Cast):
            return self.convert(self.eval(e.operand, env), e.type)
        if isinstance(e, Unary):
            v = self.eval(e.operand, env)
            return Val(v.kind, (-np.asarray(v.data)).astype(_F32))
        if isinstance(e, Binary):
            return self.arith(e.op, self.eval(e.left, env), self.eval(e.right, env))
        if isinstance(e, Ternary):
            c = self.relation(e.cond, env)
            a, b = self.eval(e.a, env), self.eval(e.b, env)
            if a.kind == "t" or b.kind == "t":
                a, b = self.convert(a, "color"), self.convert(b, "color")
                return _t(np.where(np.asarray(c)[..., None], a.data, b.data))
            return _f(np.where(c, a.data, b.data))
        if isinstance(e, Call):
            args = [self.eval(a, env) for a in e.args]
            if e.name in self.checked.functions:
                f = self.checked.functions[e.name]
                outputs = {}
                result = self.call_user(f, args, outputs)
                for k, p in enumerate(f.params):       # output arguments are variables
                    if p.output:
                        scope, old = self.lookup(e.args[k].name, env)
                        scope[e.args[k].name] = self.convert(outputs[p.name], p.type)
                return result
            return self.builtin(e.name, args)
        raise RSLError(f"evaluator: unsupported expression {type(e).__name__}")

    def arith(self, op, a: Val, b: Val) -> Val:
        x = np.asarray(a.data, _F32)
        y = np.asarray(b.data, _F32)
        if op == ".":
            return _f(np.sum(x * y, axis=-1, dtype=_F32))
        if op == "^":
            return _t(np.cross(x, y).astype(_F32))
        kind = "t" if "t" in (a.kind, b.kind) else "f"
        if kind == "t":
            if a.kind == "f":
                x = x[..., None]
            if b.kind == "f":
                y = y[..., None]
        r = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[op](x, y)
        return Val(kind, np.asarray(r, dtype=_F32))

    def call_user(self, f: FunctionDef, args, outputs: dict | None = None) -> Val:
        """Run ``f``; the final values of its output parameters go into ``outputs``."""
        scope = {}
        for p, a in zip(f.params, args):
            scope[p.name] = self.convert(a, p.type)
        try:
            self.exec_block(f.body, [scope])
            result = Val("f", _F32(0))
        except _Return as r:
            result = self.convert(r.value, f.return_type)
        if outputs is not None:
            outputs.update({p.name: scope[p.name] for p in f.params if p.output})
        return result

    # -- built-ins ---------------------------------------------------------------------
    def builtin(self, name, args) -> Val:
        d = [np.asarray(a.data, _F32) if a.kind != "s" else a.data for a in args]
        if name == "noise":
            return _f(self.noise(d[0]))
        if name == "texture":
            # point lookup of the texel holding (s, t) (row 0 = t 0) in ``textures[map]``
            img = np.asarray(self.textures[d[0]], _F32)
            if img.ndim == 2:
                img = img[..., None]
            rows, cols = img.shape[:2]
            col = np.clip(np.floor(d[2] * cols).astype(np.int64), 0, cols - 1)
            row = np.clip(np.floor(d[3] * rows).astype(np.int64), 0, rows - 1)
            ch = int(np.asarray(d[1]).reshape(-1)[0])
            return _f(img[row, col, ch].astype(_F32))
        if name == "atan" and len(d) == 2:
            return _f(np.arctan2(d[0], d[1]).astype(_F32))
        if name == "abs":
            return _f(np.abs(d[0]))
        if name == "smoothstep":
            e0, e1, x = np.broadcast_arrays(d[0], d[1], d[2])
            t = np.clip((x - e0) / np.where(e1 > e0, e1 - e0, _F32(1)), 0, 1).astype(_F32)
            s = ((_F32(3) - _F32(2) * t) * t * t).astype(_F32)
            s = np.where(x < e0, _F32(0), np.where(x >= e1, _F32(1), s))
            return _f(s)
        if name == "step":
            return _f((d[1] >= d[0]).astype(_F32))
        if name == "mix":
            a, b, t = args
            if a.kind == "t":
                tt = d[2][..., None] if t.kind == "f" else d[2]
                return _t((_F32(1) - tt) * d[0] + tt * d[1])
            return _f((_F32(1) - d[2]) * d[0] + d[2] * d[1])
        if name == "clamp":
            return Val(args[0].kind, np.clip(d[0], d[1], d[2]).astype(_F32))
        if name in ("min", "max"):
            fn = np.minimum if name == "min" else np.maximum
            r = d[0]
            for x in d[1:]:
                r = fn(r, x)
            return Val(args[0].kind, r.astype(_F32))
        if name in ("acos", "asin", "cos", "sin", "tan", "sqrt", "exp", "floor", "ceil"):
            fn = {"acos": np.arccos, "asin": np.arcsin, "cos": np.cos, "sin": np.sin, "tan": np.tan,
                  "sqrt": np.sqrt, "exp": np.exp, "floor": np.floor, "ceil": np.ceil}[name]
            return _f(fn(d[0]).astype(_F32))
        if name == "pow":
            return _f(np.power(d[0], d[1]).astype(_F32))
        if name == "degrees":
            return _f((d[0] * _F32(180.0 / np.pi)).astype(_F32))
        if name == "radians":
            return _f((d[0] * _F32(np.pi / 180.0)).astype(_F32))
        if name in ("xcomp", "ycomp", "zcomp"):
            return _f(d[0][..., "xyz".index(name[0])])
        if name == "comp":
            index = np.asarray(d[1])
            if index.ndim or not 0 <= int(index) <= 2:
                raise RSLError("evaluator: comp() needs a constant index 0..2")
            return _f(d[0][..., int(index)])
        if name == "length":
            return _f(np.sqrt(np.sum(d[0] * d[0], axis=-1)).astype(_F32))
        if name == "normalize":
            n = np.sqrt(np.sum(d[0] * d[0], axis=-1, keepdims=True))
            return _t((d[0] / np.maximum(n, _F32(1e-30))).astype(_F32))
        if name == "faceforward":
            n, i = d[0], d[1]
            ng = d[2] if len(d) > 2 else np.asarray(self.globals["Ng"].data, _F32)
            sign = np.where(np.sum(-i * ng, axis=-1, keepdims=True) >= 0, _F32(1), _F32(-1))
            return _t((n * sign).astype(_F32))
        if name in ("transform", "ntransform", "vtransform"):
            return _t(d[-1])
        if name == "ambient":
            shape = np.asarray(self.globals["P"].data).shape
            return _t(np.broadcast_to(self.ambient_rgb, shape).astype(_F32))
        if name == "diffuse":
            n = d[0]
            total = np.zeros(n.shape, _F32)
            for direction, colour in self.distant:
                cos = np.maximum(np.sum(n * direction, axis=-1, keepdims=True), 0).astype(_F32)
                total = (total + colour * cos).astype(_F32)
            return _t(total)
        if name in ("Du", "Dv"):                 # du = dv = 0 (see shade)
            return Val(args[0].kind, np.zeros(np.shape(d[0]), _F32))
        if name == "calculatenormal":
            p = d[0].astype(np.float64)
            if p.ndim < 3:
                raise RSLError("evaluator: calculatenormal needs a grid of points (R, C, 3)")
            du = _forward_difference(p, axis=1)
            dv = _forward_difference(p, axis=0)
            n = np.cross(du, dv)
            n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
            return _t(n.astype(_F32))
        raise RSLError(f"evaluator: built-in {name}() is not implemented")
