//! A YAML tree that remembers where every node came from, and a serde deserializer over it whose
//! errors carry the YAML path and line/column.
//!
//! Scenes are read in two passes: serde-saphyr parses the text into [`Node`]s (with locations),
//! `--set path=value` overrides edit the tree, and then typed configs (with `deny_unknown_fields`)
//! are deserialised from sub-trees. Solver crates receive only their own `params` sub-tree, so the
//! runtime never needs to know their config types, and their errors still point at the YAML line.

use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::sync::Arc;

/// Where a node came from: a file (or `--set`) and a 1-based line and column.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Loc {
    pub source: Arc<str>,
    pub line: u64,
    pub column: u64,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}", self.source)
        } else {
            write!(f, "{}:{}:{}", self.source, self.line, self.column)
        }
    }
}

/// A configuration error: where, which YAML path, and what was expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ConfigError {
    pub loc: Option<Loc>,
    pub path: String,
    pub msg: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.loc, self.path.is_empty()) {
            (Some(l), false) => write!(f, "{l}: `{}`: {}", self.path, self.msg),
            (Some(l), true) => write!(f, "{l}: {}", self.msg),
            (None, false) => write!(f, "`{}`: {}", self.path, self.msg),
            (None, true) => write!(f, "{}", self.msg),
        }
    }
}

impl de::Error for ConfigError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        ConfigError {
            loc: None,
            path: String::new(),
            msg: msg.to_string(),
        }
    }
}

impl ConfigError {
    pub fn at(node: &Node, path: &str, msg: impl Into<String>) -> ConfigError {
        ConfigError {
            loc: Some(node.loc.clone()),
            path: path.to_string(),
            msg: msg.into(),
        }
    }

    fn located(mut self, loc: &Loc, path: &str) -> ConfigError {
        if self.loc.is_none() {
            self.loc = Some(loc.clone());
        }
        if self.path.is_empty() {
            self.path = path.to_string();
        }
        self
    }
}

/// The value of a node.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Node>),
    /// Keys in source order, each with its own location.
    Map(Vec<(String, Loc, Node)>),
}

/// A YAML node with its location.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub loc: Loc,
    pub value: Value,
}

impl Node {
    /// Parses YAML text; `source` names it in messages (a file path).
    pub fn parse(text: &str, source: &str) -> Result<Node, ConfigError> {
        let src: Arc<str> = Arc::from(source);
        // YAML 1.2 booleans only: `y`, `n`, `yes`, `on` stay strings (a wall `axis: y` is the
        // letter, not `true`).
        let mut options = serde_saphyr::Options::default();
        options.strict_booleans = true;
        let raw: RawNode = serde_saphyr::from_str_with_options(text, options).map_err(|e| {
            let loc = e.location().map(|l| Loc {
                source: src.clone(),
                line: l.line(),
                column: l.column(),
            });
            // serde-saphyr's message repeats the location and a snippet; keep its first line.
            let msg = e.to_string();
            let first = msg
                .lines()
                .next()
                .unwrap_or("")
                .trim_start_matches("error: ")
                .to_string();
            let first = match first.split_once(": ") {
                Some((head, tail)) if head.starts_with("line ") => tail.to_string(),
                _ => first,
            };
            ConfigError {
                loc,
                path: String::new(),
                msg: first,
            }
        })?;
        Ok(raw.into_node(&src))
    }

    pub fn is_null(&self) -> bool {
        matches!(self.value, Value::Null)
    }

    /// Child of a mapping by key.
    pub fn get(&self, key: &str) -> Option<&Node> {
        match &self.value {
            Value::Map(m) => m.iter().find(|(k, _, _)| k == key).map(|(_, _, n)| n),
            _ => None,
        }
    }

    /// Location of a mapping's key (for "unknown key" or "field" errors).
    pub fn key_loc(&self, key: &str) -> Option<&Loc> {
        match &self.value {
            Value::Map(m) => m.iter().find(|(k, _, _)| k == key).map(|(_, l, _)| l),
            _ => None,
        }
    }

    /// Deserialises a typed config from this node; `path` is the node's YAML path for messages.
    pub fn deserialize<T: de::DeserializeOwned>(&self, path: &str) -> Result<T, ConfigError> {
        T::deserialize(NodeDe {
            node: self,
            path: path.to_string(),
        })
    }

    /// A short name of the node's type, for messages.
    pub fn type_name(&self) -> &'static str {
        match self.value {
            Value::Null => "null",
            Value::Bool(_) => "a boolean",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a number",
            Value::Str(_) => "a string",
            Value::Seq(_) => "a list",
            Value::Map(_) => "a mapping",
        }
    }

    /// Applies a `--set a.b[2].c=value` override. The value is parsed as YAML (so `1e-3`, `true`,
    /// `[1, 2]` work); missing mapping keys are created; the new node is located at `--set`.
    pub fn set_path(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (path, value) = assignment.split_once('=').ok_or_else(|| ConfigError {
            loc: None,
            path: String::new(),
            msg: format!("--set `{assignment}`: expected PATH=VALUE, e.g. schedule.end_time=0.5"),
        })?;
        let path = path.trim();
        let source = format!("--set {assignment}");
        let mut new = Node::parse(value, &source)?;
        new.relocate(&Arc::from(source.as_str()));
        let mut cur = self;
        let mut walked = String::new();
        for seg in split_path(path).map_err(|m| ConfigError {
            loc: None,
            path: path.into(),
            msg: m,
        })? {
            cur = match seg {
                Seg::Key(k) => {
                    if !walked.is_empty() {
                        walked.push('.');
                    }
                    walked.push_str(&k);
                    let loc = cur.loc.clone();
                    if cur.is_null() {
                        cur.value = Value::Map(Vec::new());
                    }
                    match &mut cur.value {
                        Value::Map(m) => {
                            if let Some(i) = m.iter().position(|(kk, _, _)| *kk == k) {
                                &mut m[i].2
                            } else {
                                m.push((
                                    k,
                                    loc.clone(),
                                    Node {
                                        loc,
                                        value: Value::Null,
                                    },
                                ));
                                &mut m.last_mut().expect("just pushed").2
                            }
                        }
                        _ => {
                            return Err(ConfigError {
                                loc: Some(loc),
                                path: walked,
                                msg: format!("--set `{path}`: this node is not a mapping"),
                            })
                        }
                    }
                }
                Seg::Index(i) => {
                    walked.push_str(&format!("[{i}]"));
                    let loc = cur.loc.clone();
                    let len = match &cur.value {
                        Value::Seq(s) => s.len(),
                        _ => usize::MAX,
                    };
                    match &mut cur.value {
                        Value::Seq(s) if i < len => &mut s[i],
                        Value::Seq(_) => {
                            return Err(ConfigError {
                                loc: Some(loc),
                                path: walked,
                                msg: format!(
                                    "--set `{path}`: index {i} is past the end of a list of {len}"
                                ),
                            })
                        }
                        _ => {
                            return Err(ConfigError {
                                loc: Some(loc),
                                path: walked,
                                msg: format!("--set `{path}`: this node is not a list"),
                            })
                        }
                    }
                }
            };
        }
        *cur = new;
        Ok(())
    }

    fn relocate(&mut self, src: &Arc<str>) {
        self.loc.source = src.clone();
        match &mut self.value {
            Value::Seq(s) => s.iter_mut().for_each(|n| n.relocate(src)),
            Value::Map(m) => m.iter_mut().for_each(|(_, l, n)| {
                l.source = src.clone();
                n.relocate(src)
            }),
            _ => {}
        }
    }
}

enum Seg {
    Key(String),
    Index(usize),
}

fn split_path(path: &str) -> Result<Vec<Seg>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && rest.is_empty() {
            return Err("empty path segment".into());
        }
        if !key.is_empty() {
            out.push(Seg::Key(key.to_string()));
        }
        while let Some(stripped) = rest.strip_prefix('[') {
            let close = stripped.find(']').ok_or("unclosed `[`")?;
            let i: usize = stripped[..close]
                .parse()
                .map_err(|_| format!("bad index `{}`", &stripped[..close]))?;
            out.push(Seg::Index(i));
            rest = &stripped[close + 1..];
        }
        if !rest.is_empty() {
            return Err(format!("unexpected `{rest}` in path"));
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Reading serde-saphyr output into Nodes.

struct RawNode(serde_saphyr::Spanned<RawValue>);
struct RawValue(RawKind);
enum RawKind {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<RawNode>),
    Map(Vec<(serde_saphyr::Spanned<String>, RawNode)>),
}

impl RawNode {
    fn into_node(self, src: &Arc<str>) -> Node {
        let loc = |l: &serde_saphyr::Location| Loc {
            source: src.clone(),
            line: l.line(),
            column: l.column(),
        };
        let here = loc(&self.0.referenced);
        let value = match self.0.value.0 {
            RawKind::Null => Value::Null,
            RawKind::Bool(b) => Value::Bool(b),
            RawKind::Int(i) => Value::Int(i),
            RawKind::Float(f) => Value::Float(f),
            RawKind::Str(s) => Value::Str(s),
            RawKind::Seq(v) => Value::Seq(v.into_iter().map(|n| n.into_node(src)).collect()),
            RawKind::Map(m) => Value::Map(
                m.into_iter()
                    .map(|(k, n)| (k.value, loc(&k.referenced), n.into_node(src)))
                    .collect(),
            ),
        };
        Node { loc: here, value }
    }
}

impl<'de> Deserialize<'de> for RawNode {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        serde_saphyr::Spanned::<RawValue>::deserialize(d).map(RawNode)
    }
}

impl<'de> Deserialize<'de> for RawValue {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("any YAML value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Bool(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Int(v)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawValue, E> {
                i64::try_from(v)
                    .map(|i| RawValue(RawKind::Int(i)))
                    .or(Ok(RawValue(RawKind::Float(v as f64))))
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Float(v)))
            }
            fn visit_str<E>(self, v: &str) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Str(v.to_string())))
            }
            fn visit_string<E>(self, v: String) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Str(v)))
            }
            fn visit_unit<E>(self) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Null))
            }
            fn visit_none<E>(self) -> Result<RawValue, E> {
                Ok(RawValue(RawKind::Null))
            }
            fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<RawValue, D::Error> {
                RawValue::deserialize(d)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<RawValue, A::Error> {
                let mut v = Vec::new();
                while let Some(n) = a.next_element::<RawNode>()? {
                    v.push(n);
                }
                Ok(RawValue(RawKind::Seq(v)))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<RawValue, A::Error> {
                let mut v: Vec<(serde_saphyr::Spanned<String>, RawNode)> = Vec::new();
                while let Some(k) = a.next_key::<serde_saphyr::Spanned<String>>()? {
                    if v.iter().any(|(kk, _)| kk.value == k.value) {
                        return Err(de::Error::custom(format!("duplicate key `{}`", k.value)));
                    }
                    let n = a.next_value::<RawNode>()?;
                    v.push((k, n));
                }
                Ok(RawValue(RawKind::Map(v)))
            }
        }
        d.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------------------------
// A serde Deserializer over Nodes.

struct NodeDe<'a> {
    node: &'a Node,
    path: String,
}

impl<'a> NodeDe<'a> {
    fn child_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }
    fn locate<T>(&self, r: Result<T, ConfigError>) -> Result<T, ConfigError> {
        r.map_err(|e| e.located(&self.node.loc, &self.path))
    }
    fn type_err<T>(&self, expected: &str) -> Result<T, ConfigError> {
        Err(ConfigError::at(
            self.node,
            &self.path,
            format!("expected {expected}, found {}", self.node.type_name()),
        ))
    }
}

macro_rules! forward_int {
    ($($m:ident),*) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
            match self.node.value {
                Value::Int(i) => { let r = v.visit_i64(i); self.locate(r) }
                _ => self.type_err("an integer"),
            }
        }
    )*};
}

impl<'de, 'a> de::Deserializer<'de> for NodeDe<'a> {
    type Error = ConfigError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        let r = match &self.node.value {
            Value::Null => v.visit_unit(),
            Value::Bool(b) => v.visit_bool(*b),
            Value::Int(i) => v.visit_i64(*i),
            Value::Float(f) => v.visit_f64(*f),
            Value::Str(s) => v.visit_str(s),
            Value::Seq(s) => v.visit_seq(SeqDe {
                items: s,
                i: 0,
                path: &self.path,
            }),
            Value::Map(m) => v.visit_map(MapDe {
                items: m,
                i: 0,
                path: &self.path,
                pending: None,
            }),
        };
        self.locate(r)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        let r = match self.node.value {
            Value::Float(f) => v.visit_f64(f),
            Value::Int(i) => v.visit_f64(i as f64),
            _ => return self.type_err("a number"),
        };
        self.locate(r)
    }
    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_f64(v)
    }
    forward_int!(
        deserialize_i8,
        deserialize_i16,
        deserialize_i32,
        deserialize_i64,
        deserialize_u8,
        deserialize_u16,
        deserialize_u32,
        deserialize_u64
    );
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        match self.node.value {
            Value::Bool(b) => {
                let r = v.visit_bool(b);
                self.locate(r)
            }
            _ => self.type_err("true or false"),
        }
    }
    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        let r = match &self.node.value {
            Value::Str(s) => v.visit_str(s),
            Value::Int(i) => v.visit_string(i.to_string()),
            Value::Float(f) => v.visit_string(f.to_string()),
            Value::Bool(b) => v.visit_string(b.to_string()),
            _ => return self.type_err("a string"),
        };
        self.locate(r)
    }
    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_str(v)
    }
    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_str(v)
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        if self.node.is_null() {
            let r = v.visit_none();
            self.locate(r)
        } else {
            v.visit_some(self)
        }
    }
    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        if self.node.is_null() {
            let r = v.visit_unit();
            self.locate(r)
        } else {
            self.type_err("null")
        }
    }
    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        v: V,
    ) -> Result<V::Value, ConfigError> {
        self.deserialize_unit(v)
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        v: V,
    ) -> Result<V::Value, ConfigError> {
        v.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        match &self.node.value {
            Value::Seq(s) => {
                let r = v.visit_seq(SeqDe {
                    items: s,
                    i: 0,
                    path: &self.path,
                });
                self.locate(r)
            }
            _ => self.type_err("a list"),
        }
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        _len: usize,
        v: V,
    ) -> Result<V::Value, ConfigError> {
        self.deserialize_seq(v)
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        _len: usize,
        v: V,
    ) -> Result<V::Value, ConfigError> {
        self.deserialize_seq(v)
    }
    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        match &self.node.value {
            Value::Map(m) => {
                let r = v.visit_map(MapDe {
                    items: m,
                    i: 0,
                    path: &self.path,
                    pending: None,
                });
                self.locate(r)
            }
            _ => self.type_err("a mapping"),
        }
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        _fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, ConfigError> {
        self.deserialize_map(v)
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _n: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, ConfigError> {
        let r = match &self.node.value {
            Value::Str(s) => v.visit_enum(s.as_str().into_deserializer()),
            Value::Map(m) if m.len() == 1 => {
                let (k, _, n) = &m[0];
                v.visit_enum(EnumDe {
                    variant: k,
                    node: n,
                    path: self.child_path(k),
                })
            }
            _ => {
                return self.type_err(&format!(
                    "one of {}",
                    variants
                        .iter()
                        .map(|s| format!("`{s}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            }
        };
        self.locate(r)
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_str(v)
    }
    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        v.visit_unit()
    }
    fn deserialize_bytes<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ConfigError> {
        self.type_err("bytes (unsupported)")
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ConfigError> {
        self.type_err("bytes (unsupported)")
    }
    fn deserialize_i128<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_i64(v)
    }
    fn deserialize_u128<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ConfigError> {
        self.deserialize_u64(v)
    }
}

struct SeqDe<'a> {
    items: &'a [Node],
    i: usize,
    path: &'a str,
}

impl<'de, 'a> SeqAccess<'de> for SeqDe<'a> {
    type Error = ConfigError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, ConfigError> {
        let Some(n) = self.items.get(self.i) else {
            return Ok(None);
        };
        let path = format!("{}[{}]", self.path, self.i);
        self.i += 1;
        seed.deserialize(NodeDe { node: n, path }).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.items.len() - self.i)
    }
}

struct MapDe<'a> {
    items: &'a [(String, Loc, Node)],
    i: usize,
    path: &'a str,
    pending: Option<(&'a Node, String)>,
}

impl<'de, 'a> MapAccess<'de> for MapDe<'a> {
    type Error = ConfigError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ConfigError> {
        let Some((k, loc, n)) = self.items.get(self.i) else {
            return Ok(None);
        };
        self.i += 1;
        let path = if self.path.is_empty() {
            k.clone()
        } else {
            format!("{}.{k}", self.path)
        };
        let key = seed
            .deserialize(de::value::StrDeserializer::<ConfigError>::new(k))
            .map_err(|e| e.located(loc, &path))?;
        self.pending = Some((n, path));
        Ok(Some(key))
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, ConfigError> {
        let (node, path) = self
            .pending
            .take()
            .ok_or_else(|| de::Error::custom("value without key"))?;
        seed.deserialize(NodeDe { node, path })
    }
}

struct EnumDe<'a> {
    variant: &'a str,
    node: &'a Node,
    path: String,
}

impl<'de, 'a> de::EnumAccess<'de> for EnumDe<'a> {
    type Error = ConfigError;
    type Variant = NodeDe<'a>;
    fn variant_seed<V: DeserializeSeed<'de>>(
        self,
        seed: V,
    ) -> Result<(V::Value, NodeDe<'a>), ConfigError> {
        let v = seed.deserialize(de::value::StrDeserializer::<ConfigError>::new(self.variant))?;
        Ok((
            v,
            NodeDe {
                node: self.node,
                path: self.path,
            },
        ))
    }
}

impl<'de, 'a> de::VariantAccess<'de> for NodeDe<'a> {
    type Error = ConfigError;
    fn unit_variant(self) -> Result<(), ConfigError> {
        if self.node.is_null() {
            Ok(())
        } else {
            self.type_err("nothing after a unit variant")
        }
    }
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(
        self,
        seed: T,
    ) -> Result<T::Value, ConfigError> {
        seed.deserialize(self)
    }
    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, v: V) -> Result<V::Value, ConfigError> {
        de::Deserializer::deserialize_seq(self, v)
    }
    fn struct_variant<V: Visitor<'de>>(
        self,
        _f: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, ConfigError> {
        de::Deserializer::deserialize_map(self, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct P {
        mass: f64,
        n: u32,
        #[serde(default)]
        name: Option<String>,
    }

    #[test]
    fn unknown_field_is_located() {
        let n = Node::parse("a:\n  mass: 1\n  n: 2\n  mas: 3\n", "s.yaml").unwrap();
        let e = n.get("a").unwrap().deserialize::<P>("a").unwrap_err();
        assert_eq!(e.loc.as_ref().unwrap().line, 4, "{e}");
        assert!(e.to_string().contains("unknown field `mas`"), "{e}");
        assert!(e.to_string().starts_with("s.yaml:4:3: `a.mas`"), "{e}");
    }

    #[test]
    fn wrong_type_is_located() {
        let n = Node::parse("a:\n  mass: heavy\n  n: 2\n", "s.yaml").unwrap();
        let e = n.get("a").unwrap().deserialize::<P>("a").unwrap_err();
        assert_eq!(e.loc.as_ref().unwrap().line, 2, "{e}");
        assert!(
            e.to_string().contains("expected a number, found a string"),
            "{e}"
        );
    }

    #[test]
    fn missing_field_points_at_the_mapping() {
        let n = Node::parse("a:\n  mass: 1\n", "s.yaml").unwrap();
        let e = n.get("a").unwrap().deserialize::<P>("a").unwrap_err();
        assert!(e.to_string().contains("missing field `n`"), "{e}");
        assert_eq!(e.loc.as_ref().unwrap().line, 2);
    }

    #[test]
    fn ints_read_as_floats_and_set_overrides() {
        let mut n = Node::parse("a:\n  mass: 1\n  n: 2\nl: [1, 2]\n", "s.yaml").unwrap();
        n.set_path("a.mass=2.5e-3").unwrap();
        n.set_path("l[1]=7").unwrap();
        n.set_path("b.c=x").unwrap();
        let p: P = n.get("a").unwrap().deserialize("a").unwrap();
        assert_eq!(p.mass, 2.5e-3);
        let l: Vec<i64> = n.get("l").unwrap().deserialize("l").unwrap();
        assert_eq!(l, vec![1, 7]);
        assert_eq!(
            n.get("b").unwrap().get("c").unwrap().value,
            Value::Str("x".into())
        );
        assert!(n.set_path("l[5]=1").is_err());
        assert!(n.set_path("novalue").is_err());
    }

    #[test]
    fn yaml_1_1_booleans_stay_strings() {
        let n = Node::parse("axis: y\nflag: true\nother: yes\n", "s.yaml").unwrap();
        assert_eq!(n.get("axis").unwrap().value, Value::Str("y".into()));
        assert_eq!(n.get("flag").unwrap().value, Value::Bool(true));
        assert_eq!(n.get("other").unwrap().value, Value::Str("yes".into()));
    }

    #[test]
    fn syntax_error_is_located() {
        let e = Node::parse("a: [1, 2\nb: 3\n", "s.yaml").unwrap_err();
        assert!(e.loc.is_some(), "{e}");
    }
}
