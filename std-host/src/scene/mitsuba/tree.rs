//! The XML layer of the Mitsuba loader: files read with the bounded reader and parsed by
//! `roxmltree`, then expanded into a plain element tree in document order, the way Mitsuba
//! 3's parser does it before any plugin sees a property:
//!
//! * every attribute has its `$name` parameters substituted (longest name first, `\$`
//!   escapes a dollar; an undefined parameter is an error naming it);
//! * `<default name value>` adds a parameter unless it is already set (a `-D` definition or
//!   an earlier default wins) and is then dropped from the tree;
//! * `<include filename>` is replaced by the included file's elements (the children of its
//!   `<scene>` root, or the root itself), read relative to the including file's directory
//!   (or, when it is not there, the main file's), at most [`MAX_INCLUDE_DEPTH`] deep and
//!   never recursively;
//! * every file's root must carry `version`; versions before 2.0 (Mitsuba 0.6's camelCase
//!   names) are refused.
//!
//! Each element keeps its file and line, so every later error can point at it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{Loc, XmlError};

/// How deep includes may nest.
pub const MAX_INCLUDE_DEPTH: usize = 16;

/// The longest attribute value after substitution (parameters can nest, so a small file
/// could otherwise expand without bound).
pub const MAX_ATTRIBUTE_BYTES: usize = 1 << 20;

/// The most elements a scene may have after includes (a 64 MiB file has fewer).
pub const MAX_ELEMENTS: usize = 4 << 20;

/// How deep elements may nest (Mitsuba scenes use a handful of levels; the limit keeps
/// every recursive pass of the loader within a small stack).
pub const MAX_NESTING: usize = 64;

/// An element after substitution and include expansion.
#[derive(Clone, Debug)]
pub struct Elem {
    /// Tag name.
    pub tag: String,
    /// Attributes, substituted, in document order.
    pub attrs: Vec<(String, String)>,
    /// Child elements.
    pub children: Vec<Elem>,
    /// Where it is.
    pub loc: Loc,
}

impl Elem {
    /// The attribute `name`.
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Parameters: `-D` definitions first, then defaults as they are met.
#[derive(Clone, Debug, Default)]
pub struct Params {
    entries: Vec<(String, String)>,
}

impl Params {
    /// Parameters from `name=value` definitions.
    pub fn new(defines: &[(String, String)]) -> Self {
        let mut p = Self::default();
        for (k, v) in defines {
            p.add(k, v);
        }
        p
    }

    /// Adds `name` unless it is already defined.
    pub fn add(&mut self, name: &str, value: &str) {
        if !self.entries.iter().any(|(k, _)| k == name) {
            self.entries.push((name.to_string(), value.to_string()));
            // Longest name first, so `$ab` is not read as `$a` followed by `b`.
            self.entries
                .sort_by_key(|(k, _)| std::cmp::Reverse(k.len()));
        }
    }

    /// `value` with every `$name` substituted.
    fn substitute(&self, value: &str, loc: &Loc) -> Result<String, XmlError> {
        if !value.contains('$') {
            return Ok(value.to_string());
        }
        let mut out = value.to_string();
        for (k, v) in &self.entries {
            let key = format!("${k}");
            let mut pos = 0;
            while let Some(found) = out[pos..].find(&key) {
                let at = pos + found;
                if at > 0 && out.as_bytes()[at - 1] == b'\\' {
                    pos = at + key.len();
                    continue;
                }
                out.replace_range(at..at + key.len(), v);
                pos = at + v.len();
                if out.len() > MAX_ATTRIBUTE_BYTES {
                    return Err(XmlError::Invalid {
                        loc: loc.clone(),
                        message: format!(
                            "an attribute grew past {MAX_ATTRIBUTE_BYTES} bytes while substituting parameters"
                        ),
                    });
                }
            }
        }
        let bytes = out.as_bytes();
        for (i, &b) in bytes.iter().enumerate() {
            if b == b'$' && !(i > 0 && bytes[i - 1] == b'\\') {
                let name: String = out[i + 1..]
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                return Err(XmlError::Invalid {
                    loc: loc.clone(),
                    message: format!(
                        "undefined parameter ${name} (define it with <default name=\"{name}\" value=\"…\"/> or -D {name}=…)"
                    ),
                });
            }
        }
        Ok(out.replace("\\$", "$"))
    }
}

/// The offset of the first tag that opens nesting level `limit + 1`, by a scan that skips
/// comments, CDATA, processing instructions and declarations and honours quotes inside
/// tags (malformed text is left to the parser).
fn too_deep(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| {
        b[from.min(b.len())..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(b.len(), |p| from + p + pat.len())
    };
    let (mut i, mut depth) = (0usize, 0usize);
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = find(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(i + 2, b">");
        } else {
            let start = i;
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                let c = b[j];
                match quote {
                    Some(q) if c == q => quote = None,
                    Some(_) => {}
                    None if c == b'"' || c == b'\'' => quote = Some(c),
                    None if c == b'>' => break,
                    None => {}
                }
                j += 1;
            }
            if !(j < b.len() && b[j - 1] == b'/') {
                depth += 1;
                if depth > limit {
                    return Some(start);
                }
            }
            i = j + 1;
        }
    }
    None
}

/// Line starts of a text, for offset → line.
struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Self {
        let mut v = vec![0];
        v.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Self(v)
    }
    fn line(&self, offset: usize) -> u32 {
        (self.0.partition_point(|&s| s <= offset)).max(1) as u32
    }
}

/// The state of one expansion: parameters, include stack, element count.
pub struct Expander {
    /// The parameters.
    pub params: Params,
    stack: Vec<PathBuf>,
    elements: usize,
    /// The main file's directory: includes fall back to it, as in Mitsuba's file resolver.
    main_dir: Option<PathBuf>,
}

impl Expander {
    /// An expander with `-D` definitions.
    pub fn new(defines: &[(String, String)]) -> Self {
        Self {
            params: Params::new(defines),
            stack: Vec::new(),
            elements: 0,
            main_dir: None,
        }
    }

    /// Parses and expands the main file's `text`; `label` names it in messages, `dir`
    /// resolves includes (none: an include is an error).
    ///
    /// # Errors
    /// XML syntax, a root that is not `<scene version=…>`, and every expansion error.
    pub fn expand_main(
        &mut self,
        text: &str,
        label: &str,
        dir: Option<&Path>,
    ) -> Result<Elem, XmlError> {
        self.main_dir = dir.map(Path::to_path_buf);
        let root = self.expand_text(text, label, dir)?;
        if root.tag != "scene" {
            return Err(XmlError::Invalid {
                loc: root.loc,
                message: format!(
                    "the root element is <{}>; expected <scene version=\"3.0.0\">",
                    root.tag
                ),
            });
        }
        Ok(root)
    }

    fn expand_text(
        &mut self,
        text: &str,
        label: &str,
        dir: Option<&Path>,
    ) -> Result<Elem, XmlError> {
        let file: Arc<str> = Arc::from(label);
        // roxmltree recurses per nesting level: refuse deep nesting before it parses.
        if let Some(offset) = too_deep(text, MAX_NESTING) {
            return Err(XmlError::Invalid {
                loc: Loc {
                    file,
                    line: Lines::new(text).line(offset),
                },
                message: format!("elements nest more than {MAX_NESTING} deep"),
            });
        }
        let opts = roxmltree::ParsingOptions {
            allow_dtd: false,
            nodes_limit: u32::try_from(MAX_ELEMENTS * 2).unwrap_or(u32::MAX),
        };
        let doc =
            roxmltree::Document::parse_with_options(text, opts).map_err(|e| XmlError::Syntax {
                loc: Loc {
                    file: file.clone(),
                    line: e.pos().row,
                },
                source: e,
            })?;
        let lines = Lines::new(text);
        let root = doc.root_element();
        let loc = Loc {
            file: file.clone(),
            line: lines.line(root.range().start),
        };
        let version = root.attribute("version").ok_or_else(|| XmlError::Invalid {
            loc: loc.clone(),
            message: format!(
                "<{}> has no version attribute (Mitsuba 3 files start with <scene version=\"3.0.0\">)",
                root.tag_name().name()
            ),
        })?;
        let version = self.params.substitute(version, &loc)?;
        let major = version
            .split('.')
            .next()
            .and_then(|m| m.trim().parse::<u32>().ok())
            .ok_or_else(|| XmlError::Invalid {
                loc: loc.clone(),
                message: format!("invalid version number \"{version}\""),
            })?;
        if major < 2 {
            return Err(XmlError::Unsupported {
                loc: loc.clone(),
                message: format!(
                    "scene version {version} is a Mitsuba 0.x file (camelCase parameter names); supported: version 2.0 and later"
                ),
            });
        }
        let dir: Option<Arc<Path>> = dir.map(Arc::from);
        self.expand_node(root, &file, &lines, &dir, 0)
            .map(|mut v| v.remove(0))
    }

    /// Expands `node`; returns the element itself (one item) or, for includes of a scene,
    /// the included children (so `is_root` callers always get exactly one).
    fn expand_node(
        &mut self,
        node: roxmltree::Node<'_, '_>,
        file: &Arc<str>,
        lines: &Lines,
        dir: &Option<Arc<Path>>,
        depth: usize,
    ) -> Result<Vec<Elem>, XmlError> {
        let is_root = depth == 0;
        self.elements += 1;
        let loc = Loc {
            file: file.clone(),
            line: lines.line(node.range().start),
        };
        if depth + self.stack.len() > MAX_NESTING {
            return Err(XmlError::Invalid {
                loc,
                message: format!("elements nest more than {MAX_NESTING} deep"),
            });
        }
        if self.elements > MAX_ELEMENTS {
            return Err(XmlError::Invalid {
                loc,
                message: format!("more than {MAX_ELEMENTS} elements"),
            });
        }
        if node.tag_name().namespace().is_some() {
            return Err(XmlError::Unsupported {
                loc,
                message: format!(
                    "element <{}> has an XML namespace; Mitsuba scenes use none",
                    node.tag_name().name()
                ),
            });
        }
        let tag = node.tag_name().name().to_string();
        let mut attrs = Vec::new();
        for a in node.attributes() {
            attrs.push((
                a.name().to_string(),
                self.params.substitute(a.value(), &loc)?,
            ));
        }
        let get = |name: &str| {
            attrs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v): &(String, String)| v.clone())
        };
        if !is_root {
            match tag.as_str() {
                "default" => {
                    let (Some(name), Some(value)) = (get("name"), get("value")) else {
                        return Err(XmlError::Invalid {
                            loc,
                            message: "<default> needs `name` and `value`".into(),
                        });
                    };
                    if name.is_empty() {
                        return Err(XmlError::Invalid {
                            loc,
                            message: "<default>: the name must not be empty".into(),
                        });
                    }
                    self.params.add(&name, &value);
                    return Ok(Vec::new());
                }
                "include" => {
                    let Some(name) = get("filename") else {
                        return Err(XmlError::Invalid {
                            loc,
                            message: "<include> needs `filename`".into(),
                        });
                    };
                    return self.include(&name, &loc, dir);
                }
                _ => {}
            }
        }
        let mut children = Vec::new();
        for c in node.children().filter(roxmltree::Node::is_element) {
            children.extend(self.expand_node(c, file, lines, dir, depth + 1)?);
        }
        Ok(vec![Elem {
            tag,
            attrs,
            children,
            loc,
        }])
    }

    fn include(
        &mut self,
        name: &str,
        loc: &Loc,
        dir: &Option<Arc<Path>>,
    ) -> Result<Vec<Elem>, XmlError> {
        let Some(d) = dir else {
            return Err(XmlError::Unsupported {
                loc: loc.clone(),
                message: format!(
                    "<include filename=\"{name}\">: this scene text has no directory to read files from"
                ),
            });
        };
        // Mitsuba's resolver: the including file's directory first, then the main file's.
        let path = match &self.main_dir {
            Some(main) if !d.join(name).exists() && main.join(name).exists() => main.join(name),
            _ => d.join(name),
        };
        if self.stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(XmlError::Invalid {
                loc: loc.clone(),
                message: format!("includes nest more than {MAX_INCLUDE_DEPTH} deep"),
            });
        }
        let canon = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        if self.stack.contains(&canon) {
            return Err(XmlError::Invalid {
                loc: loc.clone(),
                message: format!("<include> of {} includes itself", path.display()),
            });
        }
        let text = crate::input::read_text_bounded(
            &path,
            crate::input::MAX_SCENE_FILE_BYTES,
            "included file",
        )
        .map_err(|source| XmlError::Include {
            loc: loc.clone(),
            source,
        })?;
        self.stack.push(canon);
        let sub_dir = path.parent().map(Path::to_path_buf);
        let root = self.expand_text(&text, &path.display().to_string(), sub_dir.as_deref());
        self.stack.pop();
        let root = root?;
        if root.tag == "scene" {
            Ok(root.children)
        } else {
            Ok(vec![root])
        }
    }
}
