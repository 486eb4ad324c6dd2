"""The generic, table-driven payload codec (hand-written; MicroPython-compatible, struct only).

`Catalog` encodes and decodes every message of a catalog from the tables `make gen` writes into
protocol/wire/messages.py (the Python side's counterpart of firmware/common/ns_frame.[ch], which
the generated C tables drive): one code for every message, so a board's heap holds the code once
and the catalog as data.  Messages are dicts.  MicroPython's struct.pack silently truncates
out-of-range integers, so the encoder range-checks every field.

A message's layout is one short string (a string, not tuples of field tuples: on MicroPython each
small constant object costs ~70 bytes of heap for good): "<" then the fixed fields' struct chars
in FIELDS order (an array's length before its char), then for a variable-length last field "|"
and either "s" (UTF-8 text) or its items' struct format (members named in `items`, or a bare
scalar).
"""

from struct import calcsize, pack, unpack_from

from .errors import FieldValueError, PayloadLengthError, UnknownMessageError


def snake_upper(name):
    """'AckStatus' -> 'ACK_STATUS': an enum's prefix in its members' constant names."""
    out = ""
    for i, ch in enumerate(name):
        if ch.isupper() and i and not name[i - 1].isupper():
            out += "_"
        out += ch.upper()
    return out


def _bad_value(msg, field, value, lo, hi):
    raise FieldValueError("%s.%s = %r: must be an integer in %d..%d" % (msg, field, value, lo, hi))


def _bad_type(msg, field, value, want):
    raise FieldValueError("%s.%s = %r: must be a %s" % (msg, field, value, want))


def _bad_count(msg, field, value, lo, hi):
    if not isinstance(value, (list, tuple, bytes, bytearray)):
        raise FieldValueError("%s.%s = %r: must be a list" % (msg, field, value))
    raise FieldValueError("%s.%s has %d items: must have %d..%d" % (msg, field, len(value), lo, hi))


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
        raise FieldValueError("%s.%s is not valid UTF-8: %r" % (msg, field, raw)) from None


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


_NONE = {}  # the enum fields of a message without any


class Catalog:
    """encode/decode/message_id/message_name/enum_name over one catalog's tables:
    names {id: name}, ids {name: id}, fields {id: field names in wire order}, enum_fields
    {id: {field: enum}}, max_len {id: {field: n}}, enums {enum: {member: value}}, ranges
    {struct char: (lo, hi)}, layout {id: layout string}, items {id: ((member, enum), ...)}."""

    def __init__(self, names, ids, fields, enum_fields, max_len, enums, ranges, layout, items):
        self.names = names
        self.ids = ids
        self.fields = fields
        self.enum_fields = enum_fields
        self.max_len = max_len
        self.enums = enums
        self.ranges = ranges
        self.layout = layout
        self.items = items

    def message_id(self, msg):
        """The id of a message given by id or name; raises UnknownMessageError."""
        if isinstance(msg, str):
            i = self.ids.get(msg)
            if i is None:
                raise UnknownMessageError("no message named %r in the catalog" % (msg,))
            return i
        if msg not in self.names:
            raise UnknownMessageError("no message with id %r in the catalog" % (msg,))
        return msg

    def message_name(self, msg_id):
        name = self.names.get(msg_id)
        if name is None:
            raise UnknownMessageError("no message with id 0x%02x in the catalog" % msg_id)
        return name

    def enum_name(self, enum, value):
        """Member name of an enum value, or None when the value is not a member."""
        for k, v in self.enums[enum].items():
            if v == value:
                return k
        return None

    def constant(self, name):
        """An enum member by its constant's name (ACK_STATUS_OK: AckStatus.OK), None when there
        is none (the generated module's __getattr__)."""
        for enum, members in self.enums.items():
            p = snake_upper(enum)
            if name.startswith(p) and name[len(p) : len(p) + 1] == "_":
                v = members.get(name[len(p) + 1 :])
                if v is not None:
                    return v
        return None

    def _enum_value(self, msg, field, enum, name):
        value = self.enums[enum].get(name)
        if value is None:
            raise FieldValueError(
                "%s.%s = %r: not a member of %s (%s)"
                % (msg, field, name, enum, ", ".join(sorted(self.enums[enum])))
            )
        return value

    def _int(self, msg, field, k, c, enum, v):
        """v checked against struct char c's range (an enum member may be given by name)."""
        if enum is not None and isinstance(v, str):
            v = self._enum_value(msg, _label(field, k), enum, v)
        lo, hi = self.ranges[c]
        if not isinstance(v, int) or not lo <= v <= hi:
            _bad_value(msg, _label(field, k), v, lo, hi)
        return v

    def _encode(self, i, d):
        """Payload bytes of message i from a dict of field values, every field checked."""
        msg = self.names[i]
        layout = self.layout[i]
        names = self.fields[i]
        enums = self.enum_fields.get(i, _NONE)
        check = self._int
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
                args.append(check(msg, name, None, c, enums.get(name), v))
                continue
            if not isinstance(v, (list, tuple)) or len(v) != n:
                _bad_count(msg, name, v, n, n)
            for k in range(n):
                args.append(check(msg, name, k, c, enums.get(name), v[k]))
            n = 0
        bar = layout.find("|")
        head = pack(layout if bar < 0 else layout[:bar], *args)
        if bar < 0:
            return head
        name = names[f]
        most = self.max_len[i][name]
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
        members = self.items.get(i)
        for it in items:
            if members is None:  # bare scalars
                out.append(pack(ifmt, check(msg, name, "", ifmt[1], enums.get(name), it)))
            else:
                vals = [check(msg, name, m[0], ifmt[1 + j], m[1], it[m[0]])
                        for j, m in enumerate(members)]  # fmt: skip
                out.append(pack(ifmt, *vals))
        return b"".join(out)

    def _decode(self, i, p):
        """Dict of field values of message i from a payload whose length is checked first."""
        msg = self.names[i]
        layout = self.layout[i]
        names = self.fields[i]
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
        most = self.max_len[i][name]
        ifmt = layout[bar + 1 :]
        isize = 1 if ifmt == "s" else calcsize(ifmt)
        n = p[size]
        if n > most or len(p) != size + 1 + n * isize:
            _bad_var_length(msg, name, len(p), n, size + 1, isize, most)
        if ifmt == "s":
            out[name] = _text(msg, name, p[size + 1 :])
            return out
        members = self.items.get(i)
        items = []
        for j in range(size + 1, len(p), isize):
            t = unpack_from(ifmt, p, j)
            if members is None:
                items.append(t[0])
            else:
                items.append({m[0]: t[x] for x, m in enumerate(members)})
        out[name] = items
        return out

    def encode(self, msg, fields=None):
        """Payload bytes of message `msg` (id or name) from a dict of field values."""
        i = self.message_id(msg)
        try:
            return self._encode(i, fields or {})
        except KeyError as e:
            raise FieldValueError("%s: missing field %s" % (self.names[i], e)) from None
        except TypeError as e:
            raise FieldValueError("%s: bad field value (%s)" % (self.names[i], e)) from None

    def decode(self, msg_id, payload):
        """Dict of field values of message `msg_id` from its payload bytes."""
        if msg_id not in self.layout:
            raise UnknownMessageError("no message with id 0x%02x in the catalog" % msg_id)
        return self._decode(msg_id, payload)
