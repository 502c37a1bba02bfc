//! Cells and columns of a sweep's results table: a [`Summary`](crate::Summary) (or any
//! `Serialize` struct) flattened into named columns, and the CSV dialect of the files.
//!
//! **Flattening.** A struct's fields become columns named by their path (`composition.min_sigma`);
//! a scalar is one cell; `None` (JSON `null`) is an empty cell; a sequence, a map, a tuple or an
//! `Option` of a struct is one cell holding its compact JSON text (`[17.85]`, `[]`,
//! `[{"name":"towfish",…}]`). So the columns depend on the type only, never on the values: a
//! run with three stalled vehicles has the same header as one with none.
//!
//! **CSV.** One header line, then one line per row, `\n` line ends; a field is quoted (with
//! doubled quotes) only when it holds a comma, a quote or a line break; numbers are Rust's
//! shortest round-trip formatting of `f64` (`{}`), so every value reads back exactly; a
//! non-finite float is an empty cell (as `summary.json` writes it `null`); booleans are
//! `true` / `false`.

use std::fmt::{self, Write as _};

use serde::ser::{self, Impossible, Serialize};

/// One cell of a results row.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Cell {
    /// No value (a JSON `null`, a run that produced no summary).
    Empty,
    /// `true` / `false`.
    Bool(bool),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer (run indices, seeds, counts).
    UInt(u64),
    /// A float; written empty when not finite.
    Float(f64),
    /// Text (names, JSON of nested lists, error messages).
    Text(String),
}

impl Cell {
    /// The cell as a number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Cell::Int(i) => Some(i as f64),
            Cell::UInt(u) => Some(u as f64),
            Cell::Float(x) if x.is_finite() => Some(x),
            _ => None,
        }
    }
}

impl fmt::Display for Cell {
    /// The CSV field (quoted when needed).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Cell::Empty => Ok(()),
            Cell::Bool(b) => write!(f, "{b}"),
            Cell::Int(i) => write!(f, "{i}"),
            Cell::UInt(u) => write!(f, "{u}"),
            Cell::Float(x) if x.is_finite() => write!(f, "{x}"),
            Cell::Float(_) => Ok(()),
            Cell::Text(s) => f.write_str(&csv_field(s)),
        }
    }
}

/// A CSV field: quoted (with doubled quotes) only when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        std::borrow::Cow::Owned(format!("\"{}\"", s.replace('"', "\"\"")))
    } else {
        std::borrow::Cow::Borrowed(s)
    }
}

/// One CSV line (with its `\n`) of `cells`.
pub fn csv_line<T: fmt::Display>(cells: &[T]) -> String {
    let mut line = String::new();
    for (i, c) in cells.iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        let _ = write!(line, "{c}");
    }
    line.push('\n');
    line
}

/// The header line of `names` (quoted where needed).
pub fn csv_header(names: &[String]) -> String {
    let quoted: Vec<_> = names.iter().map(|n| csv_field(n)).collect();
    csv_line(&quoted)
}

/// Why a CSV text could not be read back.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {reason}")]
pub struct CsvError {
    /// 1-based line of the text.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// A CSV text read back: the header and the rows, every field as its text.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// Parses the dialect this module writes (RFC 4180 quoting; an empty text has no header).
    ///
    /// # Errors
    ///
    /// An unterminated quote, text after a closing quote, or a row whose length differs from
    /// the header's.
    pub fn parse(text: &str) -> Result<CsvTable, CsvError> {
        let mut records: Vec<(usize, Vec<String>)> = Vec::new();
        let mut fields = Vec::new();
        let mut field = String::new();
        let mut chars = text.chars().peekable();
        let (mut line, mut start_line) = (1, 1);
        let mut any = false;
        while let Some(c) = chars.next() {
            any = true;
            match c {
                '"' if field.is_empty() => loop {
                    match chars.next() {
                        Some('"') if chars.peek() == Some(&'"') => {
                            chars.next();
                            field.push('"');
                        }
                        Some('"') => {
                            if !matches!(chars.peek(), None | Some(',' | '\n' | '\r')) {
                                return Err(CsvError {
                                    line,
                                    reason: "text after a closing quote".into(),
                                });
                            }
                            break;
                        }
                        Some(ch) => {
                            if ch == '\n' {
                                line += 1;
                            }
                            field.push(ch);
                        }
                        None => {
                            return Err(CsvError {
                                line: start_line,
                                reason: "unterminated quoted field".into(),
                            });
                        }
                    }
                },
                ',' => fields.push(std::mem::take(&mut field)),
                '\r' if chars.peek() == Some(&'\n') => {}
                '\n' => {
                    fields.push(std::mem::take(&mut field));
                    records.push((start_line, std::mem::take(&mut fields)));
                    line += 1;
                    start_line = line;
                    any = false;
                }
                _ => field.push(c),
            }
        }
        if any {
            fields.push(field);
            records.push((start_line, fields));
        }
        let mut records = records.into_iter();
        let Some((_, header)) = records.next() else {
            return Ok(CsvTable::default());
        };
        let mut rows = Vec::new();
        for (at, r) in records {
            if r.len() != header.len() {
                return Err(CsvError {
                    line: at,
                    reason: format!("{} fields, the header has {}", r.len(), header.len()),
                });
            }
            rows.push(r);
        }
        Ok(CsvTable { header, rows })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

// ---------------------------------------------------------------------------------------------
// Flattening through serde

/// The columns of `value` (a struct) as `(name, cell)` pairs, flattened as the module docs
/// say, leaving out the top-level fields named in `skip`.
///
/// # Errors
///
/// If `value` is not a struct (or its serialization fails).
///
/// # Example
///
/// ```
/// use towfleet_sim::sweep::{Cell, flatten};
/// let columns = flatten(&towfleet_sim::Summary::default(), &["wall_time_s"]).unwrap();
/// assert_eq!(columns[0], ("scenario".to_string(), Cell::Text(String::new())));
/// assert!(columns.iter().any(|(name, _)| name == "composition.min_sigma"));
/// assert!(columns.iter().all(|(name, _)| name != "wall_time_s"));
/// ```
pub fn flatten<T: Serialize>(
    value: &T,
    skip: &[&str],
) -> Result<Vec<(String, Cell)>, FlattenError> {
    let mut out = Vec::new();
    value.serialize(Top {
        out: &mut out,
        skip,
    })?;
    Ok(out)
}

/// A value that cannot be flattened into columns.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("cannot flatten into columns: {0}")]
pub struct FlattenError(String);

impl ser::Error for FlattenError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        FlattenError(msg.to_string())
    }
}

type Res<T = ()> = Result<T, FlattenError>;

/// The top level: must be a struct.
struct Top<'a> {
    out: &'a mut Vec<(String, Cell)>,
    skip: &'a [&'a str],
}

macro_rules! not_a_struct {
    ($($f:ident: $t:ty),*) => {$(
        fn $f(self, _: $t) -> Res { Err(FlattenError("the top level is not a struct".into())) }
    )*};
}

impl<'a> ser::Serializer for Top<'a> {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = Impossible<(), FlattenError>;
    type SerializeTuple = Impossible<(), FlattenError>;
    type SerializeTupleStruct = Impossible<(), FlattenError>;
    type SerializeTupleVariant = Impossible<(), FlattenError>;
    type SerializeMap = Impossible<(), FlattenError>;
    type SerializeStruct = Fields<'a>;
    type SerializeStructVariant = Impossible<(), FlattenError>;

    not_a_struct!(serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32,
        serialize_i64: i64, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32,
        serialize_u64: u64, serialize_f32: f32, serialize_f64: f64, serialize_char: char,
        serialize_str: &str, serialize_bytes: &[u8]);

    fn serialize_none(self) -> Res {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Res {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Res {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Res {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Res {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_seq(self, _: Option<usize>) -> Res<Self::SerializeSeq> {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_tuple(self, _: usize) -> Res<Self::SerializeTuple> {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Res<Self::SerializeTupleStruct> {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Res<Self::SerializeTupleVariant> {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_map(self, _: Option<usize>) -> Res<Self::SerializeMap> {
        Err(FlattenError("the top level is not a struct".into()))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Res<Fields<'a>> {
        Ok(Fields {
            out: self.out,
            prefix: String::new(),
            skip: self.skip,
        })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Res<Self::SerializeStructVariant> {
        Err(FlattenError("the top level is not a struct".into()))
    }
}

/// The fields of a struct being flattened under `prefix`.
struct Fields<'a> {
    out: &'a mut Vec<(String, Cell)>,
    prefix: String,
    skip: &'a [&'a str],
}

impl ser::SerializeStruct for Fields<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Res {
        if self.prefix.is_empty() && self.skip.contains(&key) {
            return Ok(());
        }
        let name = format!("{}{key}", self.prefix);
        v.serialize(Column {
            out: self.out,
            name,
            in_option: false,
        })
    }
    fn end(self) -> Res {
        Ok(())
    }
}

/// One field's value: a cell, or a nested struct's columns.
struct Column<'a> {
    out: &'a mut Vec<(String, Cell)>,
    name: String,
    in_option: bool,
}

impl Column<'_> {
    fn cell(self, c: Cell) -> Res {
        self.out.push((self.name, c));
        Ok(())
    }
    fn json<T: ?Sized + Serialize>(self, v: &T) -> Res {
        let text = to_json(v)?;
        self.cell(Cell::Text(text))
    }
}

/// A compound value written as JSON text into one cell (sequences, maps, tuples); `close`
/// ends it (one or two brackets).
struct JsonCell<'a> {
    column: Column<'a>,
    json: Json,
    close: &'static str,
}

impl JsonCell<'_> {
    /// A cell opening `open` (inside `{"variant":` for an enum variant's data).
    fn new<'a>(
        column: Column<'a>,
        variant: Option<&str>,
        open: char,
        close: &'static str,
    ) -> JsonCell<'a> {
        let mut json = Json::default();
        if let Some(v) = variant {
            json.open('{');
            json.key_str(v);
        }
        json.item();
        json.open(open);
        JsonCell {
            column,
            json,
            close,
        }
    }

    fn end_cell(mut self) -> Res {
        for c in self.close.chars() {
            self.json.close(c);
        }
        let text = self.json.finish()?;
        self.column.cell(Cell::Text(text))
    }
}

macro_rules! json_compound {
    ($tr:path, $method:ident) => {
        impl $tr for JsonCell<'_> {
            type Ok = ();
            type Error = FlattenError;
            fn $method<T: ?Sized + Serialize>(&mut self, v: &T) -> Res {
                v.serialize(&mut self.json)
            }
            fn end(self) -> Res {
                self.end_cell()
            }
        }
    };
}
json_compound!(ser::SerializeSeq, serialize_element);
json_compound!(ser::SerializeTuple, serialize_element);
json_compound!(ser::SerializeTupleStruct, serialize_field);
json_compound!(ser::SerializeTupleVariant, serialize_field);

impl ser::SerializeStructVariant for JsonCell<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Res {
        self.json.key_str(key);
        v.serialize(&mut self.json)
    }
    fn end(self) -> Res {
        self.end_cell()
    }
}

impl ser::SerializeMap for JsonCell<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, k: &T) -> Res {
        k.serialize(KeySer(&mut self.json))
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> Res {
        v.serialize(&mut self.json)
    }
    fn end(self) -> Res {
        self.end_cell()
    }
}

/// A struct inside an `Option`: JSON, so the columns never depend on the value.
enum StructColumn<'a> {
    Flat(Fields<'a>),
    Json(JsonCell<'a>),
}

impl ser::SerializeStruct for StructColumn<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Res {
        match self {
            StructColumn::Flat(f) => ser::SerializeStruct::serialize_field(f, key, v),
            StructColumn::Json(j) => {
                j.json.key_str(key);
                v.serialize(&mut j.json)
            }
        }
    }
    fn end(self) -> Res {
        match self {
            StructColumn::Flat(f) => ser::SerializeStruct::end(f),
            StructColumn::Json(j) => j.end_cell(),
        }
    }
}

impl<'a> ser::Serializer for Column<'a> {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = JsonCell<'a>;
    type SerializeTuple = JsonCell<'a>;
    type SerializeTupleStruct = JsonCell<'a>;
    type SerializeTupleVariant = JsonCell<'a>;
    type SerializeMap = JsonCell<'a>;
    type SerializeStruct = StructColumn<'a>;
    type SerializeStructVariant = JsonCell<'a>;

    fn serialize_bool(self, v: bool) -> Res {
        self.cell(Cell::Bool(v))
    }
    fn serialize_i8(self, v: i8) -> Res {
        self.cell(Cell::Int(v.into()))
    }
    fn serialize_i16(self, v: i16) -> Res {
        self.cell(Cell::Int(v.into()))
    }
    fn serialize_i32(self, v: i32) -> Res {
        self.cell(Cell::Int(v.into()))
    }
    fn serialize_i64(self, v: i64) -> Res {
        self.cell(Cell::Int(v))
    }
    fn serialize_u8(self, v: u8) -> Res {
        self.cell(Cell::UInt(v.into()))
    }
    fn serialize_u16(self, v: u16) -> Res {
        self.cell(Cell::UInt(v.into()))
    }
    fn serialize_u32(self, v: u32) -> Res {
        self.cell(Cell::UInt(v.into()))
    }
    fn serialize_u64(self, v: u64) -> Res {
        self.cell(Cell::UInt(v))
    }
    fn serialize_f32(self, v: f32) -> Res {
        self.cell(Cell::Float(v.into()))
    }
    fn serialize_f64(self, v: f64) -> Res {
        self.cell(Cell::Float(v))
    }
    fn serialize_char(self, v: char) -> Res {
        self.cell(Cell::Text(v.to_string()))
    }
    fn serialize_str(self, v: &str) -> Res {
        self.cell(Cell::Text(v.to_string()))
    }
    fn serialize_bytes(self, v: &[u8]) -> Res {
        self.json(v)
    }
    fn serialize_none(self) -> Res {
        self.cell(Cell::Empty)
    }
    fn serialize_some<T: ?Sized + Serialize>(mut self, v: &T) -> Res {
        self.in_option = true;
        v.serialize(self)
    }
    fn serialize_unit(self) -> Res {
        self.cell(Cell::Empty)
    }
    fn serialize_unit_struct(self, _: &'static str) -> Res {
        self.cell(Cell::Empty)
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, variant: &'static str) -> Res {
        self.cell(Cell::Text(variant.to_string()))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        v: &T,
    ) -> Res {
        let mut json = Json::default();
        ser::Serializer::serialize_newtype_variant(&mut json, name, index, variant, v)?;
        let text = json.finish()?;
        self.cell(Cell::Text(text))
    }
    fn serialize_seq(self, _: Option<usize>) -> Res<JsonCell<'a>> {
        Ok(JsonCell::new(self, None, '[', "]"))
    }
    fn serialize_tuple(self, len: usize) -> Res<JsonCell<'a>> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_struct(self, _: &'static str, len: usize) -> Res<JsonCell<'a>> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Res<JsonCell<'a>> {
        Ok(JsonCell::new(self, Some(variant), '[', "]}"))
    }
    fn serialize_map(self, _: Option<usize>) -> Res<JsonCell<'a>> {
        Ok(JsonCell::new(self, None, '{', "}"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Res<StructColumn<'a>> {
        if self.in_option {
            Ok(StructColumn::Json(JsonCell::new(self, None, '{', "}")))
        } else {
            Ok(StructColumn::Flat(Fields {
                prefix: format!("{}.", self.name),
                out: self.out,
                skip: &[],
            }))
        }
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Res<JsonCell<'a>> {
        Ok(JsonCell::new(self, Some(variant), '{', "}}"))
    }
}

// ---------------------------------------------------------------------------------------------
// Compact JSON text

/// `v` as compact JSON: floats in Rust's shortest round-trip form (`{:?}`, so `1e-7` and
/// `1.0`), non-finite floats as `null`, as `summary.json` writes them.
///
/// # Errors
///
/// A map key that is not a string or a number.
pub fn to_json<T: ?Sized + Serialize>(v: &T) -> Result<String, FlattenError> {
    let mut json = Json::default();
    v.serialize(&mut json)?;
    json.finish()
}

/// A compact JSON writer: the text, and for each open container whether it has an item yet.
#[derive(Default)]
struct Json {
    text: String,
    /// One entry per open `[`/`{`: whether an item was written.
    open: Vec<bool>,
    /// A map key was written, its value is next.
    after_key: bool,
}

impl Json {
    fn open(&mut self, c: char) {
        self.text.push(c);
        self.open.push(false);
    }

    /// A separator before the next item of the innermost container.
    fn item(&mut self) {
        if self.after_key {
            self.after_key = false;
            return;
        }
        if let Some(has) = self.open.last_mut() {
            if *has {
                self.text.push(',');
            }
            *has = true;
        }
    }

    fn key_str(&mut self, k: &str) {
        self.item();
        self.string(k);
        self.text.push(':');
        self.after_key = true;
    }

    fn close(&mut self, c: char) {
        self.open.pop();
        self.text.push(c);
    }

    fn string(&mut self, s: &str) {
        self.text.push('"');
        for ch in s.chars() {
            match ch {
                '"' => self.text.push_str("\\\""),
                '\\' => self.text.push_str("\\\\"),
                '\n' => self.text.push_str("\\n"),
                '\r' => self.text.push_str("\\r"),
                '\t' => self.text.push_str("\\t"),
                c if (c as u32) < 0x20 => {
                    let _ = write!(self.text, "\\u{:04x}", c as u32);
                }
                c => self.text.push(c),
            }
        }
        self.text.push('"');
    }

    fn raw(&mut self, s: &str) {
        self.item();
        self.text.push_str(s);
    }

    fn finish(self) -> Res<String> {
        Ok(self.text)
    }
}

/// Map keys: strings, or numbers written as strings.
struct KeySer<'a>(&'a mut Json);

macro_rules! key_number {
    ($($f:ident: $t:ty),*) => {$(
        fn $f(self, v: $t) -> Res { self.0.key_str(&v.to_string()); Ok(()) }
    )*};
}

impl ser::Serializer for KeySer<'_> {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = Impossible<(), FlattenError>;
    type SerializeTuple = Impossible<(), FlattenError>;
    type SerializeTupleStruct = Impossible<(), FlattenError>;
    type SerializeTupleVariant = Impossible<(), FlattenError>;
    type SerializeMap = Impossible<(), FlattenError>;
    type SerializeStruct = Impossible<(), FlattenError>;
    type SerializeStructVariant = Impossible<(), FlattenError>;
    key_number!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64,
        serialize_char: char, serialize_str: &str);
    fn serialize_bool(self, _: bool) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_f32(self, _: f32) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_f64(self, _: f64) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_bytes(self, _: &[u8]) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_none(self) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, variant: &'static str) -> Res {
        self.0.key_str(variant);
        Ok(())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Res {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_seq(self, _: Option<usize>) -> Res<Self::SerializeSeq> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_tuple(self, _: usize) -> Res<Self::SerializeTuple> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Res<Self::SerializeTupleStruct> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Res<Self::SerializeTupleVariant> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_map(self, _: Option<usize>) -> Res<Self::SerializeMap> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Res<Self::SerializeStruct> {
        Err(FlattenError("a map key must be a string".into()))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Res<Self::SerializeStructVariant> {
        Err(FlattenError("a map key must be a string".into()))
    }
}

impl<'a> ser::Serializer for &'a mut Json {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = JsonSeq<'a>;
    type SerializeTuple = JsonSeq<'a>;
    type SerializeTupleStruct = JsonSeq<'a>;
    type SerializeTupleVariant = JsonSeq<'a>;
    type SerializeMap = JsonSeq<'a>;
    type SerializeStruct = JsonSeq<'a>;
    type SerializeStructVariant = JsonSeq<'a>;

    fn serialize_bool(self, v: bool) -> Res {
        self.raw(if v { "true" } else { "false" });
        Ok(())
    }
    fn serialize_i8(self, v: i8) -> Res {
        self.serialize_i64(v.into())
    }
    fn serialize_i16(self, v: i16) -> Res {
        self.serialize_i64(v.into())
    }
    fn serialize_i32(self, v: i32) -> Res {
        self.serialize_i64(v.into())
    }
    fn serialize_i64(self, v: i64) -> Res {
        self.raw(&v.to_string());
        Ok(())
    }
    fn serialize_u8(self, v: u8) -> Res {
        self.serialize_u64(v.into())
    }
    fn serialize_u16(self, v: u16) -> Res {
        self.serialize_u64(v.into())
    }
    fn serialize_u32(self, v: u32) -> Res {
        self.serialize_u64(v.into())
    }
    fn serialize_u64(self, v: u64) -> Res {
        self.raw(&v.to_string());
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Res {
        self.serialize_f64(v.into())
    }
    fn serialize_f64(self, v: f64) -> Res {
        if v.is_finite() {
            self.raw(&format!("{v:?}"));
        } else {
            self.raw("null");
        }
        Ok(())
    }
    fn serialize_char(self, v: char) -> Res {
        self.serialize_str(&v.to_string())
    }
    fn serialize_str(self, v: &str) -> Res {
        self.item();
        self.string(v);
        Ok(())
    }
    fn serialize_bytes(self, v: &[u8]) -> Res {
        use ser::SerializeSeq;
        let mut s = self.serialize_seq(Some(v.len()))?;
        for b in v {
            s.serialize_element(b)?;
        }
        s.end()
    }
    fn serialize_none(self) -> Res {
        self.raw("null");
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Res {
        self.raw("null");
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Res {
        self.serialize_unit()
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, variant: &'static str) -> Res {
        self.serialize_str(variant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Res {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        v: &T,
    ) -> Res {
        self.item();
        self.open('{');
        self.key_str(variant);
        v.serialize(&mut *self)?;
        self.close('}');
        Ok(())
    }
    fn serialize_seq(self, _: Option<usize>) -> Res<JsonSeq<'a>> {
        self.item();
        self.open('[');
        Ok(JsonSeq {
            json: self,
            close: "]",
        })
    }
    fn serialize_tuple(self, len: usize) -> Res<JsonSeq<'a>> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_struct(self, _: &'static str, len: usize) -> Res<JsonSeq<'a>> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Res<JsonSeq<'a>> {
        self.item();
        self.open('{');
        self.key_str(variant);
        self.item();
        self.open('[');
        Ok(JsonSeq {
            json: self,
            close: "]}",
        })
    }
    fn serialize_map(self, _: Option<usize>) -> Res<JsonSeq<'a>> {
        self.item();
        self.open('{');
        Ok(JsonSeq {
            json: self,
            close: "}",
        })
    }
    fn serialize_struct(self, _: &'static str, len: usize) -> Res<JsonSeq<'a>> {
        self.serialize_map(Some(len))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Res<JsonSeq<'a>> {
        self.item();
        self.open('{');
        self.key_str(variant);
        self.item();
        self.open('{');
        Ok(JsonSeq {
            json: self,
            close: "}}",
        })
    }
}

/// An open JSON container; `close` is what ends it (one or two brackets).
struct JsonSeq<'a> {
    json: &'a mut Json,
    close: &'static str,
}

impl JsonSeq<'_> {
    fn end_all(self) -> Res {
        for c in self.close.chars() {
            self.json.close(c);
        }
        Ok(())
    }
}

macro_rules! json_seq {
    ($tr:path, $method:ident) => {
        impl $tr for JsonSeq<'_> {
            type Ok = ();
            type Error = FlattenError;
            fn $method<T: ?Sized + Serialize>(&mut self, v: &T) -> Res {
                v.serialize(&mut *self.json)
            }
            fn end(self) -> Res {
                self.end_all()
            }
        }
    };
}
json_seq!(ser::SerializeSeq, serialize_element);
json_seq!(ser::SerializeTuple, serialize_element);
json_seq!(ser::SerializeTupleStruct, serialize_field);
json_seq!(ser::SerializeTupleVariant, serialize_field);

impl ser::SerializeMap for JsonSeq<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, k: &T) -> Res {
        k.serialize(KeySer(self.json))
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> Res {
        v.serialize(&mut *self.json)
    }
    fn end(self) -> Res {
        self.end_all()
    }
}

impl ser::SerializeStruct for JsonSeq<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Res {
        self.json.key_str(key);
        v.serialize(&mut *self.json)
    }
    fn end(self) -> Res {
        self.end_all()
    }
}

impl ser::SerializeStructVariant for JsonSeq<'_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Res {
        self.json.key_str(key);
        v.serialize(&mut *self.json)
    }
    fn end(self) -> Res {
        self.end_all()
    }
}
