"""Writes protocol/wire/messages.py: the catalog as plain `struct` code for MicroPython.

The generated module has no construct and no classes per message: messages are dicts, so the
same code runs on CPython, the MicroPython unix port and a MicroPython board.  MicroPython's
struct.pack silently truncates out-of-range integers, so the encoder range-checks every field.

Table-driven: one generic `_encode`/`_decode` over each message's layout string (_LAYOUT) and the
catalog tables the module exports anyway (FIELDS, ENUM_FIELDS, MAX_LEN), not a function per
message.  On a MicroPython board the module's code and constants stay in the heap for good; the
function-per-message codec kept 49 KB there, this one 36 KB (bench/mpy_robot.py).
"""

from __future__ import annotations

from ..schema import SCALAR_BY_TYPE, FieldSpec, MessageSpec, link_specs


def _snake_upper(name: str) -> str:
    out = ""
    for i, ch in enumerate(name):
        if ch.isupper() and i and not name[i - 1].isupper():
            out += "_"
        out += ch.upper()
    return out


def enum_constant(enum: str, member: str) -> str:
    return f"{_snake_upper(enum)}_{member}"


def _fmt(t: str) -> str:
    return SCALAR_BY_TYPE[t][0]


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, line: str = "", indent: int = 0) -> None:
        self.lines.append(("    " * indent + line).rstrip())

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


def _fixed_fields(spec: MessageSpec) -> list[FieldSpec]:
    return [f for f in spec.fields if not f.variable]


def _var_field(spec: MessageSpec) -> FieldSpec | None:
    return next((f for f in spec.fields if f.variable), None)


def _fixed_format(spec: MessageSpec) -> str:
    fmt = ""
    for f in _fixed_fields(spec):
        fmt += (str(f.length) if f.kind == "array" else "") + _fmt(f.type)
    return fmt


def _range_table() -> str:
    """_RANGE: struct char -> (lo, hi), what every encoder range-checks against."""
    items = [f"{c!r}: ({lo}, {hi})" for c, _, lo, hi in SCALAR_BY_TYPE.values()]
    return "_RANGE = {" + ", ".join(items) + "}"


def _layout(spec: MessageSpec) -> str:
    """One message's layout for the generic codec, as one short string (a string, not tuples of
    field tuples: on MicroPython each small constant object costs ~70 bytes of heap for good).

    The fixed fields' struct format ("<" then one char per field in FIELDS order, an array's
    length before its char), then for a variable-length last field "|" and either "s" (UTF-8
    text) or its items' struct format (members named in _ITEMS, or a bare scalar).
    """
    out = "<" + _fixed_format(spec)
    var = _var_field(spec)
    if var is not None:
        if var.kind == "text":
            out += "|s"
        elif var.members:
            out += "|<" + "".join(_fmt(m.type) for m in var.members)
        else:
            out += "|<" + _fmt(var.type)
    return out


def _items_row(spec: MessageSpec) -> str | None:
    """_ITEMS row: a struct list's members as ((name, enum or None), ...)."""
    var = _var_field(spec)
    if var is None or not var.members:
        return None
    members = "".join(f"({m.name!r}, {m.enum!r}), " for m in var.members).rstrip(" ")
    return f"    0x{spec.id:02X}: ({members}),"


_HELPERS = '''
def _bad_value(msg, field, value, lo, hi):
    raise FieldValueError("%s.%s = %r: must be an integer in %d..%d" % (msg, field, value, lo, hi))


def _bad_type(msg, field, value, want):
    raise FieldValueError("%s.%s = %r: must be a %s" % (msg, field, value, want))


def _bad_count(msg, field, value, lo, hi):
    if not isinstance(value, (list, tuple, bytes, bytearray)):
        raise FieldValueError("%s.%s = %r: must be a list" % (msg, field, value))
    raise FieldValueError(
        "%s.%s has %d items: must have %d..%d" % (msg, field, len(value), lo, hi)
    )


def _bad_length(msg, got, want):
    raise PayloadLengthError("%s payload is %d bytes, expected %s" % (msg, got, want))


def _bad_var_length(msg, field, got, n, head, size, max_n):
    if n > max_n:
        raise PayloadLengthError("%s.%s says %d items, at most %d allowed" % (msg, field, n, max_n))
    raise PayloadLengthError(
        "%s payload is %d bytes but %s says %d items (%d bytes expected)"
        % (msg, got, field, n, head + n * size)
    )


def _text(msg, field, raw):
    try:
        return str(raw, "utf-8")
    except UnicodeError:
        raise FieldValueError("%s.%s is not valid UTF-8: %r" % (msg, field, raw))


def _enum_value(msg, field, enum, name):
    value = ENUMS[enum].get(name)
    if value is None:
        raise FieldValueError(
            "%s.%s = %r: not a member of %s (%s)"
            % (msg, field, name, enum, ", ".join(sorted(ENUMS[enum])))
        )
    return value


def message_id(msg):
    """The id of a message given by id or name; raises UnknownMessageError."""
    if isinstance(msg, str):
        i = IDS.get(msg)
        if i is None:
            raise UnknownMessageError("no message named %r in the catalog" % (msg,))
        return i
    if msg not in NAMES:
        raise UnknownMessageError("no message with id %r in the catalog" % (msg,))
    return msg


def message_name(msg_id):
    name = NAMES.get(msg_id)
    if name is None:
        raise UnknownMessageError("no message with id 0x%02x in the catalog" % msg_id)
    return name


_NONE = {}  # ENUM_FIELDS of a message without enum fields


def _label(field, k):
    """The field's name in an error: k is None (scalar), an index (array), '' (a list item) or a
    member name (a list item's member)."""
    if k is None:
        return field
    if k == "":
        return field + "[]"
    if isinstance(k, int):
        return "%s[%d]" % (field, k)
    return "%s[].%s" % (field, k)


def _int(msg, field, k, c, enum, v):
    """v checked against struct char c's range (an enum member may be given by name)."""
    if enum is not None and isinstance(v, str):
        v = _enum_value(msg, _label(field, k), enum, v)
    lo, hi = _RANGE[c]
    if not isinstance(v, int) or not lo <= v <= hi:
        _bad_value(msg, _label(field, k), v, lo, hi)
    return v


def _encode(i, d):
    """Payload bytes of message i from a dict of field values, every field checked.  One code for
    every message, driven by the catalog's tables (_LAYOUT, FIELDS, ENUM_FIELDS, MAX_LEN, _ITEMS):
    a function per message would cost a board's heap several times as much."""
    msg = NAMES[i]
    layout = _LAYOUT[i]
    names = FIELDS[i]
    enums = ENUM_FIELDS.get(i, _NONE)
    args = []
    f = n = 0
    for c in layout[1:]:
        if c == "|":
            break
        if "0" <= c <= "9":
            n = n * 10 + ord(c) - 48
            continue
        name = names[f]
        f += 1
        v = d[name]
        if not n:
            args.append(_int(msg, name, None, c, enums.get(name), v))
            continue
        if not isinstance(v, (list, tuple)) or len(v) != n:
            _bad_count(msg, name, v, n, n)
        for k in range(n):
            args.append(_int(msg, name, k, c, enums.get(name), v[k]))
        n = 0
    bar = layout.find("|")
    head = pack(layout if bar < 0 else layout[:bar], *args)
    if bar < 0:
        return head
    name = names[f]
    most = MAX_LEN[i][name]
    ifmt = layout[bar + 1 :]
    if ifmt == "s":  # UTF-8 text
        s = d[name]
        if not isinstance(s, str):
            _bad_type(msg, name, s, "str")
        b = s.encode()
        if len(b) > most:
            _bad_count(msg, name, b, 0, most)
        return head + bytes((len(b),)) + b
    items = d[name]
    if not isinstance(items, (list, tuple)) or len(items) > most:
        _bad_count(msg, name, items, 0, most)
    out = [head, bytes((len(items),))]
    members = _ITEMS.get(i)
    for it in items:
        if members is None:  # bare scalars
            out.append(pack(ifmt, _int(msg, name, "", ifmt[1], enums.get(name), it)))
        else:
            vals = [_int(msg, name, m[0], ifmt[1 + j], m[1], it[m[0]])
                    for j, m in enumerate(members)]  # fmt: skip
            out.append(pack(ifmt, *vals))
    return b"".join(out)


def _decode(i, p):
    """Dict of field values of message i from a payload whose length is checked first."""
    msg = NAMES[i]
    layout = _LAYOUT[i]
    names = FIELDS[i]
    bar = layout.find("|")
    fmt = layout if bar < 0 else layout[:bar]
    size = calcsize(fmt)
    if bar < 0:
        if len(p) != size:
            _bad_length(msg, len(p), str(size))
    elif len(p) < size + 1:
        _bad_length(msg, len(p), "at least %d" % (size + 1))
    out = {}
    v = unpack_from(fmt, p, 0)
    f = k = n = 0
    for c in fmt[1:]:
        if "0" <= c <= "9":
            n = n * 10 + ord(c) - 48
            continue
        if n:
            out[names[f]] = list(v[k : k + n])
            k += n
            n = 0
        else:
            out[names[f]] = v[k]
            k += 1
        f += 1
    if bar < 0:
        return out
    name = names[f]
    most = MAX_LEN[i][name]
    ifmt = layout[bar + 1 :]
    isize = 1 if ifmt == "s" else calcsize(ifmt)
    n = p[size]
    if n > most or len(p) != size + 1 + n * isize:
        _bad_var_length(msg, name, len(p), n, size + 1, isize, most)
    if ifmt == "s":
        out[name] = _text(msg, name, p[size + 1 :])
        return out
    members = _ITEMS.get(i)
    items = []
    for j in range(size + 1, len(p), isize):
        t = unpack_from(ifmt, p, j)
        if members is None:
            items.append(t[0])
        else:
            items.append({m[0]: t[x] for x, m in enumerate(members)})
    out[name] = items
    return out


def encode(msg, fields=None):
    """Payload bytes of message `msg` (id or name) from a dict of field values."""
    i = message_id(msg)
    try:
        return _encode(i, fields or {})
    except KeyError as e:
        raise FieldValueError("%s: missing field %s" % (NAMES[i], e))
    except TypeError as e:
        raise FieldValueError("%s: bad field value (%s)" % (NAMES[i], e))


def decode(msg_id, payload):
    """Dict of field values of message `msg_id` from its payload bytes."""
    if msg_id not in _LAYOUT:
        raise UnknownMessageError("no message with id 0x%02x in the catalog" % msg_id)
    return _decode(msg_id, payload)


def enum_name(enum, value):
    """Member name of an enum value, or None when the value is not a member."""
    for k, v in ENUMS[enum].items():
        if v == value:
            return k
    return None
'''


def render(
    specs: list[MessageSpec],
    enums: dict[str, dict[str, int]],
    schema_hash: int,
    proto_version: int,
    radio_schema_hash: int,
) -> str:
    w = _Writer()
    w("# GENERATED by `make gen` (python -m protocol.codegen) from protocol/catalog.py.")
    w("# Do not edit: change the catalog and regenerate.  MicroPython-compatible (struct only).")
    w('"""Message ids, enums and payload codecs of the Nightstand protocol."""')
    w()
    w("from struct import calcsize, pack, unpack_from")
    w()
    w("from .errors import FieldValueError, PayloadLengthError, UnknownMessageError")
    w()
    w("# schema hashes per link (protocol/schema.py): a board's HELLO carries SCHEMA_HASH")
    w(f"SCHEMA_HASH = 0x{schema_hash:08X}")
    w(f"RADIO_SCHEMA_HASH = 0x{radio_schema_hash:08X}")
    w(f"PROTO_VERSION = {proto_version}")
    w()
    w("# message ids")
    for s in specs:
        w(f"{s.name} = 0x{s.id:02X}")
    w()
    w("# enum members")
    for e in sorted(enums):
        for member, value in sorted(enums[e].items(), key=lambda kv: kv[1]):
            w(f"{enum_constant(e, member)} = {value}")
    w()
    w("ENUMS = {")
    for e in sorted(enums):
        members = ", ".join(f"{k!r}: {v}" for k, v in sorted(enums[e].items(), key=lambda x: x[1]))
        w(f"    {e!r}: {{{members}}},")
    w("}")
    w("NAMES = {" + ", ".join(f"0x{s.id:02X}: {s.name!r}" for s in specs) + "}")
    w("IDS = {v: k for k, v in NAMES.items()}")
    w("COMMANDS = (" + ", ".join(f"0x{s.id:02X}" for s in specs if s.command) + ",)")
    w("FROZEN = (" + ", ".join(f"0x{s.id:02X}" for s in specs if s.frozen) + ",)")
    w("# the ids a board speaks (its own, the common and the frozen ones); any other id is")
    w("# UNKNOWN_MESSAGE to a board")
    board = link_specs(specs, "board")
    w("BOARD_LINK = (" + ", ".join(f"0x{s.id:02X}" for s in board) + ",)")
    w("# field names in wire order, for generic tools")
    w("FIELDS = {")
    for s in specs:
        w(f"    0x{s.id:02X}: (" + "".join(f"{f.name!r}, " for f in s.fields).rstrip(" ") + "),")
    w("}")
    w("# which fields hold enum values: {msg_id: {field: enum name}}")
    w("ENUM_FIELDS = {")
    for s in specs:
        ef = {f.name: f.enum for f in s.fields if f.enum}
        if ef:
            w(f"    0x{s.id:02X}: {ef!r},")
    w("}")
    w("# most items (list) or bytes (text) a variable-length field holds: {msg_id: {field: n}}")
    w("MAX_LEN = {")
    for s in specs:
        ml = {f.name: f.max_len for f in s.fields if f.kind in ("list", "text")}
        if ml:
            w(f"    0x{s.id:02X}: {ml!r},")
    w("}")
    w("# the range of each struct char the encoders check (MicroPython's pack truncates silently)")
    w(_range_table())
    w("# every message's struct layout, for the one generic encoder and decoder (see _encode)")
    w("_LAYOUT = {" + ", ".join(f"0x{s.id:02X}: {_layout(s)!r}" for s in specs) + "}")
    w("# the members of a list of structs: {msg_id: ((name, enum or None), ...)}")
    w("_ITEMS = {")
    for s in specs:
        row = _items_row(s)
        if row:
            w(row)
    w("}")
    w()
    w(_HELPERS.rstrip("\n"))
    return w.text()
