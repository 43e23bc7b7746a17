//! NPY reading for `score` (format 1.0 / 2.0 / 3.0, NEP 1 and numpy `lib/format.py`): the
//! header dictionary (a Python literal), the dtypes a graph array may have, C or Fortran order.

/// Element types of a graph array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Dtype {
    /// UCS-4 strings of `chars` characters.
    Unicode { chars: usize, big: bool },
    /// Byte strings of `len` bytes.
    Bytes { len: usize },
    /// IEEE floats of 4 or 8 bytes.
    Float { size: usize, big: bool },
    /// Integers of 1, 2, 4 or 8 bytes.
    Int {
        size: usize,
        signed: bool,
        big: bool,
    },
    /// numpy bool (1 byte).
    Bool,
}

impl Dtype {
    pub(super) fn parse(descr: &str) -> std::result::Result<Dtype, String> {
        let unknown = || {
            format!(
                "dtype '{descr}' is not a graph dtype: expected strings ('<U3' as Tigramite \
                 writes, any '<Un' / '|Sn') or 0/1 numbers (f8 f4 i8 i4 i2 i1 u1 b1)"
            )
        };
        let mut chars = descr.chars();
        let order = chars.next().ok_or_else(unknown)?;
        let big = match order {
            '<' | '|' | '=' => false,
            '>' => true,
            _ => return Err(unknown()),
        };
        let kind = chars.next().ok_or_else(unknown)?;
        if kind == 'O' {
            return Err(format!(
                "dtype '{descr}' is an object array (pickled): save the graph with \
                 np.save(path, graph.astype('<U3'))"
            ));
        }
        let size: usize = chars.as_str().parse().map_err(|_| unknown())?;
        let dt = match (kind, size) {
            ('U', n) if n >= 1 => Dtype::Unicode { chars: n, big },
            ('S', n) if n >= 1 => Dtype::Bytes { len: n },
            ('f', 4 | 8) => Dtype::Float { size, big },
            ('i', 1 | 2 | 4 | 8) => Dtype::Int {
                size,
                signed: true,
                big,
            },
            ('u', 1 | 2 | 4 | 8) => Dtype::Int {
                size,
                signed: false,
                big,
            },
            ('b', 1) => Dtype::Bool,
            _ => return Err(unknown()),
        };
        Ok(dt)
    }

    pub(super) fn item_size(self) -> usize {
        match self {
            Dtype::Unicode { chars, .. } => 4 * chars,
            Dtype::Bytes { len } => len,
            Dtype::Float { size, .. } | Dtype::Int { size, .. } => size,
            Dtype::Bool => 1,
        }
    }
}

/// A parsed NPY header.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct NpyHeader {
    pub(super) dtype: Dtype,
    pub(super) fortran: bool,
    pub(super) shape: Vec<usize>,
    /// Offset of the data.
    pub(super) data_at: usize,
}

/// A value of the header dictionary (a Python literal).
enum Lit {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// A tiny reader of the Python literal numpy writes as the header:
/// `{'descr': '<U3', 'fortran_order': False, 'shape': (4, 4, 2), }`.
struct Lexer<'a> {
    s: &'a [u8],
    at: usize,
}

impl Lexer<'_> {
    fn ws(&mut self) {
        while self.at < self.s.len() && self.s[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.at).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: u8) -> std::result::Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!(
                "expected `{}` at byte {} of the header dictionary",
                c as char, self.at
            ))
        }
    }

    fn string(&mut self) -> std::result::Result<String, String> {
        let q = self.peek().ok_or("unexpected end of the header")?;
        if q != b'\'' && q != b'"' {
            return Err(format!("expected a quoted string at byte {}", self.at));
        }
        self.at += 1;
        let start = self.at;
        while self.at < self.s.len() && self.s[self.at] != q {
            self.at += 1;
        }
        if self.at == self.s.len() {
            return Err("unterminated string in the header".into());
        }
        let out = String::from_utf8_lossy(&self.s[start..self.at]).into_owned();
        self.at += 1;
        Ok(out)
    }

    fn value(&mut self) -> std::result::Result<Lit, String> {
        match self.peek() {
            Some(b'\'' | b'"') => Ok(Lit::Str(self.string()?)),
            Some(b'(') => {
                self.at += 1;
                let mut dims = Vec::new();
                loop {
                    if self.eat(b')') {
                        break;
                    }
                    let start = self.at;
                    while self.at < self.s.len() && self.s[self.at].is_ascii_digit() {
                        self.at += 1;
                    }
                    let digits = std::str::from_utf8(&self.s[start..self.at]).unwrap_or("");
                    let dim: usize = digits
                        .parse()
                        .map_err(|_| format!("expected a dimension at byte {start}"))?;
                    // Python 2 numpy wrote longs as `3L`
                    if self.s.get(self.at) == Some(&b'L') {
                        self.at += 1;
                    }
                    dims.push(dim);
                    if !self.eat(b',') {
                        self.expect(b')')?;
                        break;
                    }
                }
                Ok(Lit::Tuple(dims))
            }
            Some(b'[') => Err(
                "a structured dtype (a list of fields): expected a plain graph \
                               array"
                    .into(),
            ),
            _ => {
                for (word, v) in [("True", true), ("False", false)] {
                    if self.s[self.at..].starts_with(word.as_bytes()) {
                        self.at += word.len();
                        return Ok(Lit::Bool(v));
                    }
                }
                Err(format!(
                    "unexpected value at byte {} of the header",
                    self.at
                ))
            }
        }
    }
}

/// Parses the NPY header at the start of `head` (which holds at least the whole header).
pub(super) fn parse_npy_header(head: &[u8]) -> std::result::Result<NpyHeader, String> {
    if !head.starts_with(b"\x93NUMPY") {
        return Err("not an NPY file (no \\x93NUMPY magic; numpy.save writes one)".into());
    }
    if head.len() < 10 {
        return Err("truncated NPY header".into());
    }
    let (major, minor) = (head[6], head[7]);
    let (len, start) = match major {
        1 => (u16::from_le_bytes([head[8], head[9]]) as usize, 10),
        2 | 3 if head.len() >= 12 => (
            u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize,
            12,
        ),
        2 | 3 => return Err("truncated NPY header".into()),
        _ => {
            return Err(format!(
                "NPY format version {major}.{minor}: supported 1.0, 2.0 and 3.0"
            ));
        }
    };
    let end = start + len;
    if head.len() < end {
        return Err(format!(
            "truncated NPY header: it needs {end} bytes, the file has {}",
            head.len()
        ));
    }
    let mut lx = Lexer {
        s: &head[start..end],
        at: 0,
    };
    lx.expect(b'{')?;
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        if lx.eat(b'}') {
            break;
        }
        let key = lx.string()?;
        if !["descr", "fortran_order", "shape"].contains(&key.as_str()) {
            return Err(format!(
                "unknown header key '{key}' (allowed: descr, fortran_order, shape)"
            ));
        }
        lx.expect(b':')?;
        let value = lx.value()?;
        match (key.as_str(), value) {
            ("descr", Lit::Str(s)) => descr = Some(s),
            ("fortran_order", Lit::Bool(b)) => fortran = Some(b),
            ("shape", Lit::Tuple(t)) => shape = Some(t),
            _ => {
                return Err(format!("header key '{key}' has a value of the wrong type"));
            }
        }
        if !lx.eat(b',') {
            lx.expect(b'}')?;
            break;
        }
    }
    let missing = |k: &str| format!("the header has no '{k}'");
    let descr = descr.ok_or_else(|| missing("descr"))?;
    Ok(NpyHeader {
        dtype: Dtype::parse(&descr)?,
        fortran: fortran.ok_or_else(|| missing("fortran_order"))?,
        shape: shape.ok_or_else(|| missing("shape"))?,
        data_at: end,
    })
}

/// The entries of a graph array in C order: marks (strings) or numbers.
pub(super) enum Entries {
    Marks(Vec<String>),
    Numbers(Vec<f64>),
}

pub(super) fn decode(dtype: Dtype, data: &[u8]) -> std::result::Result<Entries, String> {
    let size = dtype.item_size();
    let items = data.chunks_exact(size);
    let num = |b: &[u8], big: bool| -> [u8; 8] {
        let mut buf = [0u8; 8];
        if big {
            buf[..b.len()].copy_from_slice(b);
            buf[..b.len()].reverse();
        } else {
            buf[..b.len()].copy_from_slice(b);
        }
        buf
    };
    Ok(match dtype {
        Dtype::Unicode { big, .. } => Entries::Marks(
            items
                .enumerate()
                .map(|(k, b)| {
                    b.chunks_exact(4)
                        .map(|c| {
                            let c: [u8; 4] = c.try_into().expect("4 bytes");
                            if big {
                                u32::from_be_bytes(c)
                            } else {
                                u32::from_le_bytes(c)
                            }
                        })
                        .take_while(|&c| c != 0)
                        .map(|c| {
                            char::from_u32(c)
                                .ok_or_else(|| format!("element {k}: {c:#x} is not a character"))
                        })
                        .collect::<std::result::Result<String, String>>()
                })
                .collect::<std::result::Result<Vec<_>, _>>()?,
        ),
        Dtype::Bytes { .. } => Entries::Marks(
            items
                .enumerate()
                .map(|(k, b)| {
                    let b = &b[..b.iter().position(|&x| x == 0).unwrap_or(b.len())];
                    String::from_utf8(b.to_vec())
                        .map_err(|_| format!("element {k} is not UTF-8 text"))
                })
                .collect::<std::result::Result<Vec<_>, _>>()?,
        ),
        Dtype::Float { size, big } => Entries::Numbers(
            items
                .map(|b| {
                    let buf = num(b, big);
                    if size == 4 {
                        f64::from(f32::from_le_bytes(buf[..4].try_into().expect("4")))
                    } else {
                        f64::from_le_bytes(buf)
                    }
                })
                .collect(),
        ),
        Dtype::Int { size, signed, big } => Entries::Numbers(
            items
                .map(|b| {
                    let buf = num(b, big);
                    let u = u64::from_le_bytes(buf);
                    if signed {
                        // sign-extend from `size` bytes
                        let shift = 64 - 8 * size as u32;
                        (((u << shift) as i64) >> shift) as f64
                    } else {
                        u as f64
                    }
                })
                .collect(),
        ),
        Dtype::Bool => Entries::Numbers(items.map(|b| f64::from(b[0])).collect()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_parser_reads_what_numpy_writes_and_refuses_the_rest() {
        let h = parse_npy_header(&crate::export::npy_header("<U3", &[4, 4, 2])).unwrap();
        assert_eq!(
            h.dtype,
            Dtype::Unicode {
                chars: 3,
                big: false
            }
        );
        assert_eq!(
            (h.fortran, h.shape.clone(), h.data_at),
            (false, vec![4, 4, 2], 128)
        );
        // version 2.0, double quotes, Python 2 longs, Fortran order, no trailing comma
        let dict = b"{\"descr\": \"|b1\", \"shape\": (3L, 3L, 2L), \"fortran_order\": True}\n";
        let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
        v2.extend_from_slice(&(dict.len() as u32).to_le_bytes());
        v2.extend_from_slice(dict);
        let h = parse_npy_header(&v2).unwrap();
        assert_eq!(
            (h.dtype, h.fortran, h.shape),
            (Dtype::Bool, true, vec![3, 3, 2])
        );
        for (descr, ok) in [
            ("<f8", true),
            (">i4", true),
            ("|u1", true),
            ("|S3", true),
            ("<U10", true),
            ("<c16", false),
            ("|O", false),
            ("<f2", false),
        ] {
            assert_eq!(Dtype::parse(descr).is_ok(), ok, "{descr}");
        }
        assert!(Dtype::parse("|O").unwrap_err().contains("astype('<U3')"));
        let dict = b"{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': 1}";
        let mut extra = b"\x93NUMPY\x01\x00".to_vec();
        extra.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        extra.extend_from_slice(dict);
        let e = parse_npy_header(&extra).unwrap_err();
        assert!(e.contains("unknown header key 'x'"), "{e}");
        extra.truncate(40);
        assert!(parse_npy_header(&extra).unwrap_err().contains("truncated"));
        assert!(
            parse_npy_header(b"PK\x03\x04")
                .unwrap_err()
                .contains("magic")
        );
    }

    #[test]
    fn numbers_decode_in_both_byte_orders_and_widths() {
        let Entries::Numbers(v) = decode(
            Dtype::Int {
                size: 2,
                signed: true,
                big: true,
            },
            &[0, 1, 0xff, 0xff],
        )
        .unwrap() else {
            panic!()
        };
        assert_eq!(v, [1.0, -1.0]);
        let Entries::Numbers(v) = decode(
            Dtype::Float {
                size: 4,
                big: false,
            },
            &1.0f32.to_le_bytes(),
        )
        .unwrap() else {
            panic!()
        };
        assert_eq!(v, [1.0]);
        let Entries::Marks(v) = decode(Dtype::Bytes { len: 3 }, b"-->o\0\0").unwrap() else {
            panic!()
        };
        assert_eq!(v, ["-->", "o"]);
        let Entries::Marks(v) = decode(
            Dtype::Unicode {
                chars: 1,
                big: true,
            },
            &[0, 0, 0, b'x'],
        )
        .unwrap() else {
            panic!()
        };
        assert_eq!(v, ["x"]);
    }
}
