"""The firmware's C codec, generated from the message catalog.

`render(specs, enums, schema_hash)` returns `{repo-relative path: file text}` for
`firmware/common/ns_proto.h` (link constants, enums, one struct per message, declarations) and
`firmware/common/ns_proto.c` (pack/unpack per message, the catalog's payload-length check).
The driver (`python -m protocol.codegen`, i.e. `make gen`) writes or checks them.  Only what
depends on the catalog is generated: the framing (CRC-16, COBS, frame writer, receiver) and the
byte helpers are fixed C in `firmware/common/ns_frame.[ch]` and `ns_bytes.[ch]`, which the
generated files include.

The C is plain C99 for avr-libc (8-bit AVR, `-Os`, no malloc/printf/floats) and for host gcc
(`-std=c99 -Wall -Wextra -Werror -pedantic`, used by the tests).  Payloads are packed with explicit
little-endian byte shifts, so the code does not depend on the host's byte order or struct layout.
Every function body lives in the .c file, one function each, so that `-ffunction-sections
-Wl,--gc-sections` drops the messages a board never uses.

Layout of this module: small functions that each render one construct (a define, an enum, a
struct, one field's pack or unpack statement, ...).
"""

from __future__ import annotations

import re

from protocol import catalog
from protocol.schema import SCALAR_BY_TYPE, FieldSpec, MessageSpec, link_specs
from protocol.wire import crc, frame
from protocol.wire.codec import snake_upper

HEADER = "firmware/common/ns_proto.h"
SOURCE = "firmware/common/ns_proto.c"

C_TYPES = {
    "u8": "uint8_t",
    "i8": "int8_t",
    "u16": "uint16_t",
    "i16": "int16_t",
    "u32": "uint32_t",
    "i32": "int32_t",
}

# Names a field cannot have: C99 keywords, and C++ ones (the header is usable from C++).
_RESERVED = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while bool catch class delete explicit false friend mutable "
    "namespace new operator private protected public template this throw true try typename "
    "using virtual".split()
)

_DEFINE_WIDTH = 40  # column at which #define values start
_C_WIDTH = 99  # longest generated line (wrapped where a value would be longer)


class CGenError(ValueError):
    """The catalog cannot be rendered as C (name clash, C keyword, ...)."""


# ---- entry point -------------------------------------------------------------------------------


def render(
    specs: list[MessageSpec], enums: dict[str, dict[str, int]], schema_hash: int
) -> dict[str, str]:
    """The generated C files, keyed by repository-relative path."""
    for spec in specs:
        _check_struct_members(spec)
    header = _header(specs, enums, schema_hash)
    _check_unique_macros(header)
    return {HEADER: header, SOURCE: _source(specs)}


def _check_unique_macros(header: str) -> None:
    seen: set[str] = set()
    for name in re.findall(r"^#define (\w+)", header, flags=re.M):
        if name in seen:
            raise CGenError(f"two catalog entries both generate the C macro {name}: rename one")
        seen.add(name)


# ---- names -------------------------------------------------------------------------------------


def msg_macro(spec: MessageSpec) -> str:
    return spec.name.upper()


def msg_lower(spec: MessageSpec) -> str:
    return spec.name.lower()


def struct_type(spec: MessageSpec) -> str:
    return f"ns_{msg_lower(spec)}_t"


def item_type(spec: MessageSpec, f: FieldSpec) -> str:
    return f"ns_{msg_lower(spec)}_{f.name}_item_t"


def size_macro(spec: MessageSpec) -> str:
    return f"NS_{msg_macro(spec)}_SIZE"


def max_size_macro(spec: MessageSpec) -> str:
    return f"NS_{msg_macro(spec)}_MAX_SIZE"


def capacity_macro(spec: MessageSpec, f: FieldSpec) -> str:
    """Element count of an array (`_LEN`) or capacity of a list or text (`_MAX`)."""
    suffix = "LEN" if f.kind == "array" else "MAX"
    return f"NS_{msg_macro(spec)}_{f.name.upper()}_{suffix}"


def item_size_macro(spec: MessageSpec, f: FieldSpec) -> str:
    return f"NS_{msg_macro(spec)}_{f.name.upper()}_ITEM_SIZE"


def count_member(f: FieldSpec) -> str:
    """The struct member holding how many list items / text bytes are used."""
    return f"{f.name}_len" if f.kind == "text" else f"{f.name}_count"


def _check_struct_members(spec: MessageSpec) -> None:
    """Every C member name is a valid, unreserved identifier, and none is used twice."""
    names: list[str] = []
    for f in spec.fields:
        names += [count_member(f), f.name] if f.variable else [f.name]
        for m in f.members:
            _check_identifier(m.name, f"{spec.name}.{f.name}")
    for name in names:
        _check_identifier(name, spec.name)
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise CGenError(f"{spec.name}: C struct members clash: {sorted(dup)}")


def _check_identifier(name: str, where: str) -> None:
    if not re.fullmatch(r"[a-z_][a-z0-9_]*", name) or name in _RESERVED:
        raise CGenError(f"{where}: field name {name!r} cannot be used as a C struct member")


# ---- small C helpers ---------------------------------------------------------------------------


def banner(filename: str, what: str, about: tuple[str, ...] = ()) -> list[str]:
    lines = [
        f"/* {filename}: {what}",
        " *",
        " * GENERATED from protocol/catalog.py by `make gen` (protocol/codegen/cgen.py).",
        " * DO NOT EDIT: change the catalog and run `make gen`; a test fails when this is stale.",
    ]
    if about:
        lines += [" *"] + [f" * {x}" if x else " *" for x in about]
    return lines + [" */"]


HEADER_ABOUT = (
    "Plain C99 for avr-libc (and host gcc for the tests): no malloc, printf or floats.",
    "Contents: board-link constants; enums as NS_<ENUM>_<MEMBER>; ids as NS_MSG_<NAME>; per",
    "message with a payload its size(s), a struct ns_<name>_t and",
    "    uint8_t ns_pack_<name>(uint8_t *buf, const ns_<name>_t *m);   -> payload length",
    "    int8_t ns_unpack_<name>(const uint8_t *buf, uint8_t len, ns_<name>_t *m); -> 0 / NS_ERR_*",
    "and ns_payload_fits(), the catalog's payload-length check.  The framing (CRC-16, COBS,",
    "ns_frame_write() and the receiver ns_rx_t) is fixed C in ns_frame.h, included at the end.",
    "Payloads are little-endian and packed with byte shifts, so struct layout never matters.",
    "Unpack checks lengths and capacities only: enum values and ranges are for the firmware to",
    "check (ACK with NS_ACK_STATUS_BAD_VALUE).  Compile ns_proto.c with -ffunction-sections and",
    "link with -Wl,--gc-sections: a board then carries only the codecs it calls.",
)


def define(name: str, value: str, comment: str = "") -> str:
    """`#define NAME value /* comment */`, values aligned; the comment goes above a long line."""
    line = f"#define {name.ljust(_DEFINE_WIDTH - len('#define '))} {value}"
    if len(line) > _C_WIDTH:
        line = f"#define {name} \\\n    {value}"
    if not comment:
        return line
    if "\n" in line or len(line) + len(comment) + 6 > _C_WIDTH:
        return f"/* {comment} */\n{line}"
    return f"{line} /* {comment} */"


def section(title: str) -> list[str]:
    return ["", f"/* ---- {title} " + "-" * max(3, _C_WIDTH - 12 - len(title)) + " */"]


def block_comment(lines: list[str]) -> list[str]:
    if len(lines) == 1:
        return [f"/* {lines[0]} */"]
    return ["/* " + lines[0]] + [f" * {x}" if x else " *" for x in lines[1:]] + [" */"]


def function(signature: str, body: list[str]) -> list[str]:
    return ["", signature, "{", *indent(body), "}"]


def if_return(cond: str, value: str) -> list[str]:
    return [f"if ({cond}) {{", f"    return {value};", "}"]


def indent(lines: list[str]) -> list[str]:
    return [f"    {x}" if x else "" for x in lines]


def _scalar_size(t: str) -> int:
    return SCALAR_BY_TYPE[t][1]


def _ptr(base: str, off: str) -> str:
    return base if off == "0" else f"{base} + {off}"


def put_stmt(t: str, base: str, off: str, value: str) -> str:
    """Store integer `value` of scalar type `t` little-endian at `base + off`."""
    size = _scalar_size(t)
    if size == 1:
        cast = "(uint8_t)" if t.startswith("i") else ""
        return f"{base}[{off}] = {cast}{value};"
    cast = f"(uint{size * 8}_t)" if t.startswith("i") else ""
    return f"ns_put_u{size * 8}({_ptr(base, off)}, {cast}{value});"


def get_expr(t: str, base: str, off: str) -> str:
    """The value of scalar type `t` stored little-endian at `base + off`."""
    size = _scalar_size(t)
    cast = f"({C_TYPES[t]})" if t.startswith("i") else ""
    if size == 1:
        return f"{cast}{base}[{off}]"
    return f"{cast}ns_get_u{size * 8}({_ptr(base, off)})"


def _element_off(start: int, size: int) -> str:
    """Offset of element `i` of a run of `size`-byte elements starting at byte `start`."""
    step = "i" if size == 1 else f"{size} * i"
    return step if start == 0 else f"{start} + {step}"


# ---- header ------------------------------------------------------------------------------------


def _header(specs: list[MessageSpec], enums: dict[str, dict[str, int]], schema_hash: int) -> str:
    lines = banner("ns_proto.h", "Nightstand board-link protocol for the firmware.", HEADER_ABOUT)
    lines += ["", "#ifndef NS_PROTO_H", "#define NS_PROTO_H", "", "#include <stdint.h>"]
    lines += ["", "#ifdef __cplusplus", 'extern "C" {', "#endif"]
    lines += link_constants(schema_hash)
    lines += section("enums (catalog.ENUMS): NS_<ENUM>_<MEMBER>")
    for name, members in enums.items():
        lines += enum_defines(name, members)
    lines += message_ids(specs)
    for spec in specs:
        lines += message_decls(spec)
    lines += payload_fits_decl()
    lines += ["", "#ifdef __cplusplus", "}", "#endif"]
    lines += [
        "",
        "/* the fixed framing code, which uses the constants above */",
        '#include "ns_frame.h"',
    ]
    lines += ["", "#endif /* NS_PROTO_H */", ""]
    return "\n".join(lines)


def link_constants(schema_hash: int) -> list[str]:
    return section("board link (protocol/wire/frame.py, docs/board-link.md)") + [
        define("NS_PROTO_VERSION", str(catalog.PROTO_VERSION), "major version, flags bits 7-4"),
        define("NS_SCHEMA_HASH", f"0x{schema_hash:08X}UL", "protocol.schema.schema_hash()"),
        define("NS_FLAG_ACK_REQ", f"0x{frame.FLAG_ACK_REQ:02X}", "flags bit 0: please ACK"),
        define(
            "NS_FLAGS(ack_req)",
            "((uint8_t)((NS_PROTO_VERSION << 4) | ((ack_req) ? NS_FLAG_ACK_REQ : 0)))",
        ),
        define("NS_SIZE_LEN", str(frame.SIZE_LEN), "size: bytes between the delimiters"),
        define("NS_HEADER_LEN", str(frame.HEADER_LEN), "flags, seq, msg_id"),
        define("NS_PAD_LEN", str(frame.PAD_LEN), "makes both CRC bytes non-zero"),
        define("NS_CRC_LEN", str(frame.CRC_LEN), "CRC-16/KERMIT of the COBS bytes, little-endian"),
        define("NS_FRAME_OVERHEAD", str(frame.FRAME_OVERHEAD), "decoded bytes besides the payload"),
        define("NS_MAX_PAYLOAD", str(frame.MAX_PAYLOAD)),
        define("NS_MAX_DECODED", str(frame.MAX_DECODED), "size + header + payload + pad + CRC"),
        define("NS_MAX_ENCODED", str(frame.MAX_ENCODED), "COBS bytes of a frame, without 0x00"),
        define("NS_FRAME_LEAD", str(leading_delimiters()), "0x00 bytes written before a frame"),
        define("NS_WIRE_OVERHEAD", str(frame.WIRE_OVERHEAD), "wire bytes besides the payload"),
        define(
            "NS_MAX_FRAME",
            "(NS_FRAME_LEAD + NS_MAX_ENCODED + 1)",
            "wire bytes of a frame with its delimiters",
        ),
        define("NS_FRAME_CRC_INIT", f"0x{crc.FRAME_CRC_INIT:04X}u", "the frame check starts here"),
        define("NS_CRC16_INIT", f"0x{crc.CRC16_INIT:04X}u", "CRC-16/MCRF4XX (EEPROM records)"),
    ]


def leading_delimiters() -> int:
    """How many 0x00 the host's encoder writes *before* a frame (it always writes one after).

    protocol/wire/frame.py names no constant for it, so it is read off its encoder: the C encoder
    must produce exactly the host's bytes.
    """
    wire = frame.encode_frame(frame.Frame(0, frame.FROZEN_IDS[0]))
    return len(wire) - len(wire.lstrip(b"\x00"))


def enum_defines(name: str, members: dict[str, int]) -> list[str]:
    prefix = f"NS_{snake_upper(name)}_"
    return ["", f"/* {name} */"] + [define(prefix + k, str(v)) for k, v in members.items()]


def message_ids(specs: list[MessageSpec]) -> list[str]:
    lines = section("message ids")
    lines += [define(f"NS_MSG_{msg_macro(s)}", f"0x{s.id:02X}") for s in specs]
    frozen = " || ".join(f"(id) == NS_MSG_{msg_macro(s)}" for s in specs if s.frozen)
    lines += [
        "",
        "/* Frozen forever (any host can identify any firmware): accepted from any version. */",
        define("NS_MSG_IS_FROZEN(id)", f"({frozen})"),
    ]
    return lines


def message_title(spec: MessageSpec) -> str:
    tags = [f"{spec.sender} sends", f"{spec.link} link"]
    if spec.command:
        tags.append("command: ACKed")
    if spec.frozen:
        tags.append("FROZEN")
    return f"0x{spec.id:02X} {spec.name} ({', '.join(tags)})"


def message_decls(spec: MessageSpec) -> list[str]:
    lines = section(message_title(spec))
    lines += block_comment([spec.doc])
    lines += size_defines(spec)
    if not spec.fields:
        return lines + ["/* No payload: no struct, nothing to pack. */"]
    for f in spec.fields:
        if f.kind == "list" and f.members:
            lines += item_struct(spec, f)
    lines += message_struct(spec)
    lines += [
        "",
        *block_comment(codec_doc(spec)),
        pack_signature(spec) + ";",
        unpack_signature(spec) + ";",
    ]
    return lines


def codec_doc(spec: MessageSpec) -> list[str]:
    if not spec.variable:
        return [
            f"pack: writes {size_macro(spec)} bytes to buf and returns {size_macro(spec)}.",
            "unpack: 0, or NS_ERR_LENGTH unless len is exactly that.",
        ]
    var = spec.fields[-1]
    return [
        f"pack: writes at most {max_size_macro(spec)} bytes to buf and returns the payload",
        f"length, or 0 when m->{count_member(var)} > {capacity_macro(spec, var)}.",
        f"unpack: 0, NS_ERR_LENGTH (len below {size_macro(spec)} or not matching the count)",
        "or NS_ERR_CAPACITY (count over capacity); m is unspecified on error.",
    ]


def size_defines(spec: MessageSpec) -> list[str]:
    arrays = [
        define(capacity_macro(spec, f), str(f.length)) for f in spec.fields if f.kind == "array"
    ]
    if not spec.variable:
        return [define(size_macro(spec), str(spec.fixed_size), "payload bytes")] + arrays
    var = spec.fields[-1]
    lines = [
        define(
            size_macro(spec), str(spec.fixed_size + 1), f"minimum payload bytes (no {var.name})"
        ),
        define(max_size_macro(spec), str(spec.max_size)),
        define(capacity_macro(spec, var), str(var.max_len)),
    ]
    if var.kind == "list":
        lines.append(define(item_size_macro(spec, var), str(var.item_size), "bytes per item"))
    return lines + arrays


def member_comment(f: FieldSpec) -> str:
    notes = []
    if f.enum:
        notes.append(f"{f.enum}: NS_{snake_upper(f.enum)}_*")
    if f.kind == "text":
        notes.append("UTF-8; not NUL-terminated on the wire, unpack adds a NUL")
    if f.doc:
        notes.append(f.doc.strip())
    return f" /* {'; '.join(notes)} */" if notes else ""


def member_decls(spec: MessageSpec, f: FieldSpec) -> list[str]:
    comment = member_comment(f)
    if f.kind == "scalar":
        return [f"{C_TYPES[f.type]} {f.name};{comment}"]
    if f.kind == "array":
        return [f"{C_TYPES[f.type]} {f.name}[{capacity_macro(spec, f)}];{comment}"]
    cap = capacity_macro(spec, f)
    if f.kind == "text":
        return [f"uint8_t {count_member(f)};", f"char {f.name}[{cap} + 1];{comment}"]
    elem = item_type(spec, f) if f.members else C_TYPES[f.type]
    return [f"uint8_t {count_member(f)};", f"{elem} {f.name}[{cap}];{comment}"]


def item_struct(spec: MessageSpec, f: FieldSpec) -> list[str]:
    lines = ["", f"/* One item of {spec.name}.{f.name}. */", "typedef struct {"]
    for m in f.members:
        lines += indent(member_decls(spec, m))
    return lines + [f"}} {item_type(spec, f)};"]


def avr_sizeof(f: FieldSpec) -> int:
    """RAM a member takes on the AVR (1-byte alignment: no padding)."""
    if f.kind == "text":
        return f.size + 1  # the NUL kept after the text
    return f.size


def message_struct(spec: MessageSpec) -> list[str]:
    ram = sum(avr_sizeof(f) for f in spec.fields)
    lines = ["", f"/* RAM: {ram} bytes on AVR. */", "typedef struct {"]
    for f in spec.fields:
        lines += indent(member_decls(spec, f))
    return lines + [f"}} {struct_type(spec)};"]


def pack_signature(spec: MessageSpec) -> str:
    return f"uint8_t ns_pack_{msg_lower(spec)}(uint8_t *buf, const {struct_type(spec)} *m)"


def unpack_signature(spec: MessageSpec) -> str:
    return (
        f"int8_t ns_unpack_{msg_lower(spec)}(const uint8_t *buf, uint8_t len, "
        f"{struct_type(spec)} *m)"
    )


# ---- source: pack / unpack ---------------------------------------------------------------------


def _source(specs: list[MessageSpec]) -> str:
    lines = banner("ns_proto.c", "Nightstand board-link payload codecs for the firmware.")
    lines += ["", "#include <string.h>", "", '#include "ns_bytes.h"', '#include "ns_proto.h"']
    lines += section("message payloads")
    for spec in specs:
        if spec.fields:
            lines += function(pack_signature(spec), pack_body(spec))
            lines += function(unpack_signature(spec), unpack_body(spec))
    lines += payload_fits(specs)
    return "\n".join(lines) + "\n"


def pack_element(t: str, base: str, off: str, member: str) -> str:
    return put_stmt(t, base, off, member)


def unpack_element(t: str, base: str, off: str, member: str) -> str:
    return f"{member} = {get_expr(t, base, off)};"


def element_code(spec: MessageSpec, f: FieldSpec, off: int, element, const: str) -> list[str]:
    """Statements moving the integers of field `f` (at byte `off` of buf) to or from `m`.

    `element(type, base, offset, member)` is pack_element or unpack_element; `const` qualifies
    the item pointer.  A list's count byte and a text's bytes are handled by the callers.
    """
    if f.kind == "scalar":
        return [element(f.type, "buf", str(off), f"m->{f.name}")]
    if f.kind == "array":
        size = _scalar_size(f.type)
        body = [element(f.type, "buf", _element_off(off, size), f"m->{f.name}[i]")]
        return c_for(capacity_macro(spec, f), body)
    if not f.members:  # a list of integers, after its count byte
        size = _scalar_size(f.type)
        return c_for("n", [element(f.type, "buf", _element_off(off + 1, size), f"m->{f.name}[i]")])
    body = [f"{const}uint8_t *p = buf + {_element_off(off + 1, f.item_size)};"]
    member_off = 0
    for m in f.members:
        body.append(element(m.type, "p", str(member_off), f"m->{f.name}[i].{m.name}"))
        member_off += m.size
    return c_for("n", body)


def c_for(count: str, body: list[str]) -> list[str]:
    return [f"for (uint8_t i = 0; i < {count}; i++) {{", *indent(body), "}"]


def pack_field(spec: MessageSpec, f: FieldSpec, off: int) -> list[str]:
    """Statements storing field `f` of `m` at byte `off` of `buf`."""
    if f.kind == "text":
        return [f"buf[{off}] = n;", f"memcpy(buf + {off + 1}, m->{f.name}, n);"]
    count = [f"buf[{off}] = n;"] if f.kind == "list" else []
    return count + element_code(spec, f, off, pack_element, "")


def unpack_field(spec: MessageSpec, f: FieldSpec, off: int) -> list[str]:
    """Statements loading field `f` of `m` from byte `off` of `buf` (length already checked)."""
    count = [f"m->{count_member(f)} = n;"] if f.variable else []
    if f.kind == "text":
        return count + [f"memcpy(m->{f.name}, buf + {off + 1}, n);", f"m->{f.name}[n] = '\\0';"]
    return count + element_code(spec, f, off, unpack_element, "const ")


def _field_offsets(spec: MessageSpec) -> list[tuple[FieldSpec, int]]:
    out, off = [], 0
    for f in spec.fields:
        out.append((f, off))
        off += f.size
    return out


def _capacity_check(spec: MessageSpec, var: FieldSpec, error: str) -> list[str]:
    if var.max_len >= 0xFF:  # a u8 count cannot exceed it (and -Wtype-limits would object)
        return []
    return if_return(f"n > {capacity_macro(spec, var)}", error)


def _variable_len(spec: MessageSpec) -> str:
    var = spec.fields[-1]
    per_item = "" if var.kind == "text" else f" * {item_size_macro(spec, var)}"
    return f"{size_macro(spec)} + n{per_item}"


def pack_body(spec: MessageSpec) -> list[str]:
    lines: list[str] = []
    if spec.variable:
        var = spec.fields[-1]
        lines += [f"uint8_t n = m->{count_member(var)};"]
        lines += _capacity_check(spec, var, "0")
    for f, off in _field_offsets(spec):
        lines += pack_field(spec, f, off)
    if spec.variable:
        return lines + [f"return (uint8_t)({_variable_len(spec)});"]
    return lines + [f"return {size_macro(spec)};"]


def unpack_body(spec: MessageSpec) -> list[str]:
    if not spec.variable:
        lines = if_return(f"len != {size_macro(spec)}", "NS_ERR_LENGTH")
    else:
        var = spec.fields[-1]
        lines = ["uint8_t n;"]
        lines += if_return(f"len < {size_macro(spec)}", "NS_ERR_LENGTH")
        lines += [f"n = buf[{spec.fixed_size}];"]
        lines += _capacity_check(spec, var, "NS_ERR_CAPACITY")
        lines += if_return(f"len != {_variable_len(spec)}", "NS_ERR_LENGTH")
    for f, off in _field_offsets(spec):
        lines += unpack_field(spec, f, off)
    return lines + ["return 0;"]


# ---- the catalog's payload-length check --------------------------------------------------------

FITS_SIGNATURE = "int8_t ns_payload_fits(uint8_t msg_id, const uint8_t *payload, uint8_t len)"
_VAR = 0x80  # marks a count-prefixed message in the size table


def payload_fits_decl() -> list[str]:
    return section("payload lengths") + [
        "/* Does a payload of len bytes fit message msg_id?  1 fits, 0 does not, -1 the id is not",
        " * a board-link message of the catalog.  For a count-prefixed message the count (its last",
        " * fixed byte) must account for every byte.  Generated: the firmware keeps no copy. */",
        FITS_SIGNATURE + ";",
    ]


def id_runs(specs: list[MessageSpec]) -> list[tuple[int, int]]:
    """The catalog's ids as runs of consecutive ids: (first id, count)."""
    runs: list[list[int]] = []
    for s in specs:
        if runs and s.id == runs[-1][0] + runs[-1][1]:
            runs[-1][1] += 1
        else:
            runs.append([s.id, 1])
    return [(a, n) for a, n in runs]


def _var_item(spec: MessageSpec) -> tuple[int, int]:
    """(bytes per item, capacity) of a count-prefixed message's variable field."""
    var = spec.fields[-1]
    return (1 if var.kind == "text" else var.item_size), var.max_len


def _chain(pairs: list[tuple[int, int]]) -> str:
    """`(msg_id == A ? a : msg_id == B ? b : c)` over (id, value) pairs; the last is the default."""
    if len({v for _, v in pairs}) == 1:
        return str(pairs[0][1])
    expr = str(pairs[-1][1])
    for i, v in reversed(pairs[:-1]):
        expr = f"msg_id == 0x{i:02X} ? {v} : {expr}"
    return f"({expr})"


def payload_fits(specs: list[MessageSpec]) -> list[str]:
    specs = link_specs(specs, "board")  # a board answers any other id UNKNOWN_MESSAGE
    sizes = []
    for s in specs:
        if s.variable:
            if s.fixed_size + 1 >= _VAR:
                raise CGenError(f"{s.name}: fixed part too long for the size table")
            sizes.append(f"{_VAR} | {s.fixed_size + 1}")
        else:
            sizes.append(str(s.fixed_size))
    runs = ", ".join(f"0x{a:02X}, {n}" for a, n in id_runs(specs))
    var = [s for s in specs if s.variable]
    lines = section("payload lengths (the catalog's, for ns_payload_fits)")
    lines += [
        "#ifdef __AVR__",
        "#include <avr/pgmspace.h>",
        "#define NS_PROTO_FLASH PROGMEM",
        "#define NS_PROTO_FLASH_U8(p) pgm_read_byte(p)",
        "#else",
        "#define NS_PROTO_FLASH",
        "#define NS_PROTO_FLASH_U8(p) (*(const uint8_t *)(p))",
        "#endif",
        "",
        "/* every board-link id, as runs of consecutive ids: first id, how many */",
        f"static const uint8_t ns_id_runs[] NS_PROTO_FLASH = {{{runs}}};",
        f"/* the payload size of each of those ids in turn; {_VAR} | n: count-prefixed, n bytes up",
        " * to and with the count */",
        "static const uint8_t ns_sizes[] NS_PROTO_FLASH = {",
    ]
    lines += _wrapped(sizes)
    lines += ["};"]
    body = [
        "const uint8_t *r = ns_id_runs;",
        "const uint8_t *sizes = ns_sizes;",
        "do {",
        "    uint8_t d = (uint8_t)(msg_id - NS_PROTO_FLASH_U8(r));",
        "    uint8_t n = NS_PROTO_FLASH_U8(r + 1);",
        "    if (d < n) {",
        "        uint8_t size = NS_PROTO_FLASH_U8(sizes + d);",
    ]
    if not var:
        body += ["        return len == size;"]
    else:
        items = [(s.id, _var_item(s)[0]) for s in var]
        caps = [(s.id, _var_item(s)[1]) for s in var]
        # A count the 59-byte limit cannot carry needs no check; any other does.
        need_cap = any(
            (frame.MAX_PAYLOAD - s.fixed_size - 1) // _var_item(s)[0] > _var_item(s)[1] for s in var
        )
        body += [
            f"        if (!(size & {_VAR})) {{",
            "            return len == size;",
            "        }",
            f"        size &= (uint8_t)~{_VAR};",
            "        if (len < size) {",
            "            return 0;",
            "        }",
        ]
        if need_cap:
            body += [
                f"        if (payload[size - 1] > {_chain(caps)}) {{",
                "            return 0;",
                "        }",
            ]
        else:
            limit = frame.MAX_PAYLOAD
            body += [f"        /* the {limit}-byte limit keeps every count within capacity */"]
        body += [f"        return len == size + (uint16_t){_chain(items)} * payload[size - 1];"]
    body += [
        "    }",
        "    sizes += n;",
        "    r += 2;",
        "} while (r != ns_id_runs + sizeof ns_id_runs);",
        "return -1;",
    ]
    if not var:
        body.insert(0, "(void)payload;")
    return lines + function(FITS_SIGNATURE, body)


def _wrapped(values: list[str]) -> list[str]:
    """Comma-separated values in lines of at most _C_WIDTH columns, indented."""
    out, line = [], ""
    for v in values:
        item = f"{v},"
        if line and len(line) + 1 + len(item) + 4 > _C_WIDTH:
            out.append("    " + line)
            line = item
        else:
            line = f"{line} {item}" if line else item
    if line:
        out.append("    " + line)
    return out
