//! Plugins → scene description: the Mitsuba subset of `docs/mitsuba.md`, one function per
//! element kind. Every parameter a plugin is given must be read by its mapping; one that is
//! not is an error (or, lenient, a warning that it was ignored), so a typo or an unsupported
//! option never disappears silently.

use std::collections::{HashMap, HashSet};

use super::tree::Elem;
use super::values::{self, Mat4};
use super::{Described, Loc, Warning, XmlError};
use crate::scene::desc::{
    CameraDesc, LightDesc, MaterialDesc, MaterialKind, MeshDesc, RenderDesc, SceneDesc, SphereDesc,
};
use crate::scene::meshfile::ShadingNormals;
use crate::scene::{SceneError, builtin};

const BSDF_TYPES: &str = "diffuse, conductor, roughconductor, dielectric, thindielectric (--lenient only, as dielectric), plastic, roughplastic, twosided";
const SHAPE_TYPES: &str = "obj, ply, rectangle, cube, disk, sphere";
const EMITTER_TYPES: &str = "area (inside a shape), point, directional, constant";
const SENSOR_TYPES: &str = "perspective";
const INTEGRATOR_TYPES: &str = "path, volpath, volpathmis, ptracer";
const SAMPLER_TYPES: &str = "independent, stratified, multijitter, orthogonal, ldsampler";

/// Where each description entry came from, to point validation errors at the XML.
#[derive(Clone, Debug, Default)]
pub struct Origins {
    entries: HashMap<(&'static str, usize), (Loc, String)>,
    root: Option<Loc>,
}

impl Origins {
    fn add(&mut self, table: &'static str, index: usize, loc: &Loc, element: String) {
        self.entries.insert((table, index), (loc.clone(), element));
    }

    /// The XML form of a validation error of [`crate::scene::Scene::from_desc`].
    pub fn map(&self, e: SceneError) -> XmlError {
        let entry = e.field.split_once('[').and_then(|(table, rest)| {
            let index: usize = rest.split(']').next()?.parse().ok()?;
            self.entries
                .iter()
                .find(|((t, i), _)| *t == table && *i == index)
                .map(|(_, v)| v.clone())
        });
        let (loc, element) = entry.unwrap_or_else(|| {
            (
                self.root.clone().unwrap_or(Loc {
                    file: e.file.as_str().into(),
                    line: 1,
                }),
                "scene".into(),
            )
        });
        XmlError::Validation {
            loc,
            element,
            source: Box::new(e),
        }
    }
}

/// A parameter value.
#[derive(Clone, Debug)]
enum Val<'e> {
    Float(f64),
    Int(i64),
    Bool(bool),
    Str(String),
    Rgb([f64; 3]),
    Vec3([f64; 3]),
    Transform(Mat4),
    Spectrum,
    Texture(&'e Elem),
    Ref(String),
}

impl Val<'_> {
    fn kind(&self) -> &'static str {
        match self {
            Val::Float(_) => "float",
            Val::Int(_) => "integer",
            Val::Bool(_) => "boolean",
            Val::Str(_) => "string",
            Val::Rgb(_) => "rgb",
            Val::Vec3(_) => "point/vector",
            Val::Transform(_) => "transform",
            Val::Spectrum => "spectrum",
            Val::Texture(_) => "texture",
            Val::Ref(_) => "reference",
        }
    }
}

struct Prop<'e> {
    name: String,
    val: Val<'e>,
    loc: Loc,
    used: bool,
}

/// A plugin element with its parameters and nested plugin objects.
struct Obj<'e> {
    elem: &'e Elem,
    kind: String,
    props: Vec<Prop<'e>>,
    objects: Vec<&'e Elem>,
}

impl<'e> Obj<'e> {
    fn label(&self) -> String {
        format!("{} type '{}'", self.elem.tag, self.kind)
    }

    fn take(&mut self, name: &str) -> Option<(Val<'e>, Loc)> {
        let p = self.props.iter_mut().find(|p| p.name == name)?;
        p.used = true;
        Some((p.val.clone(), p.loc.clone()))
    }

    fn has(&self, name: &str) -> bool {
        self.props.iter().any(|p| p.name == name)
    }

    fn wrong(&self, name: &str, v: &Val, loc: Loc, want: &str) -> XmlError {
        XmlError::Invalid {
            loc,
            message: format!(
                "{}: parameter '{name}' is a {}; expected {want}",
                self.label(),
                v.kind()
            ),
        }
    }

    fn float(&mut self, name: &str) -> Result<Option<f64>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Float(x), _)) => Ok(Some(x)),
            Some((Val::Int(x), _)) => Ok(Some(x as f64)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a float")),
        }
    }

    fn int(&mut self, name: &str) -> Result<Option<i64>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Int(x), _)) => Ok(Some(x)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "an integer")),
        }
    }

    fn boolean(&mut self, name: &str) -> Result<Option<bool>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Bool(x), _)) => Ok(Some(x)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a boolean")),
        }
    }

    fn string(&mut self, name: &str) -> Result<Option<String>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Str(x), _)) => Ok(Some(x)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a string")),
        }
    }

    fn vec3(&mut self, name: &str) -> Result<Option<[f64; 3]>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Vec3(x), _)) => Ok(Some(x)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a point or vector")),
        }
    }

    fn transform(&mut self, name: &str) -> Result<Option<Mat4>, XmlError> {
        match self.take(name) {
            None => Ok(None),
            Some((Val::Transform(x), _)) => Ok(Some(x)),
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a transform")),
        }
    }

    /// A colour parameter: `rgb`, or a `float` (grey). Spectra and textures are outside the
    /// subset (lenient: `default`).
    fn rgb(&mut self, cx: &mut Cx, name: &str, default: [f64; 3]) -> Result<[f64; 3], XmlError> {
        let label = self.label();
        match self.take(name) {
            None => Ok(default),
            Some((Val::Rgb(x), _)) => Ok(x),
            Some((Val::Float(x), _)) => Ok([x; 3]),
            Some((Val::Int(x), _)) => Ok([x as f64; 3]),
            Some((Val::Spectrum, loc)) => {
                cx.refuse(
                    &loc,
                    format!("{label}: parameter '{name}' is a spectrum; only rgb and float values are supported"),
                    format!("the default {default:?}"),
                )?;
                Ok(default)
            }
            Some((Val::Texture(t), loc)) => {
                cx.refuse(
                    &loc,
                    format!(
                        "{label}: parameter '{name}' is a texture (type '{}'); textures are not supported, only rgb and float values",
                        t.attr("type").unwrap_or("?")
                    ),
                    format!("the default {default:?}"),
                )?;
                Ok(default)
            }
            Some((Val::Ref(id), loc)) => {
                cx.refuse(
                    &loc,
                    format!("{label}: parameter '{name}' refers to '{id}' (a texture); textures are not supported"),
                    format!("the default {default:?}"),
                )?;
                Ok(default)
            }
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "an rgb or float value")),
        }
    }

    /// A scalar that Mitsuba allows to be textured (`alpha`): float, else refused.
    fn scalar(&mut self, cx: &mut Cx, name: &str, default: f64) -> Result<f64, XmlError> {
        let label = self.label();
        match self.take(name) {
            None => Ok(default),
            Some((Val::Float(x), _)) => Ok(x),
            Some((Val::Int(x), _)) => Ok(x as f64),
            Some((Val::Texture(_) | Val::Ref(_) | Val::Spectrum, loc)) => {
                cx.refuse(
                    &loc,
                    format!("{label}: parameter '{name}' is textured; only a float is supported"),
                    format!("the default {default}"),
                )?;
                Ok(default)
            }
            Some((v, loc)) => Err(self.wrong(name, &v, loc, "a float")),
        }
    }

    /// Marks parameters that do not change the image as read.
    fn ignore(&mut self, names: &[&str]) {
        for p in &mut self.props {
            if names.contains(&p.name.as_str()) {
                p.used = true;
            }
        }
    }

    /// Every parameter not read by the mapping is an error (lenient: ignored).
    fn finish(self, cx: &mut Cx) -> Result<(), XmlError> {
        let label = self.label();
        for p in self.props.iter().filter(|p| !p.used) {
            cx.refuse(
                &p.loc,
                format!(
                    "{label}: parameter '{}' ({}) is not supported",
                    p.name,
                    p.val.kind()
                ),
                "nothing (it is ignored)".to_string(),
            )?;
        }
        Ok(())
    }
}

/// Strictness, warnings and notes.
struct Cx {
    lenient: bool,
    warnings: Vec<Warning>,
    notes: Vec<String>,
}

impl Cx {
    /// Outside the subset: an error, or (lenient) a warning naming `substitute`.
    fn refuse(&mut self, loc: &Loc, message: String, substitute: String) -> Result<(), XmlError> {
        if self.lenient {
            self.warnings.push(Warning {
                file: loc.file.to_string(),
                line: loc.line,
                message,
                substitute,
            });
            Ok(())
        } else {
            Err(XmlError::Unsupported {
                loc: loc.clone(),
                message,
            })
        }
    }

    /// A plugin type outside the subset: [`XmlError::UnsupportedType`], or a warning.
    fn refuse_type(&mut self, e: &Elem, supported: &str, substitute: &str) -> Result<(), XmlError> {
        let kind = e.attr("type").unwrap_or("").to_string();
        if self.lenient {
            self.warnings.push(Warning {
                file: e.loc.file.to_string(),
                line: e.loc.line,
                message: format!("{} type '{kind}' is not supported", e.tag),
                substitute: substitute.to_string(),
            });
            Ok(())
        } else {
            Err(XmlError::UnsupportedType {
                loc: e.loc.clone(),
                element: e.tag.clone(),
                kind,
                supported: supported.to_string(),
            })
        }
    }

    fn note(&mut self, text: String) {
        if !self.notes.contains(&text) {
            self.notes.push(text);
        }
    }
}

fn invalid(loc: &Loc, message: impl Into<String>) -> XmlError {
    XmlError::Invalid {
        loc: loc.clone(),
        message: message.into(),
    }
}

fn need<'a>(e: &'a Elem, name: &str) -> Result<&'a str, XmlError> {
    e.attr(name)
        .ok_or_else(|| invalid(&e.loc, format!("<{}> needs the attribute `{name}`", e.tag)))
}

fn parse_num(e: &Elem, s: &str) -> Result<f64, XmlError> {
    values::parse_f64(s).ok_or_else(|| {
        invalid(
            &e.loc,
            format!("<{}>: could not parse floating point value \"{s}\"", e.tag),
        )
    })
}

/// `value="x y z"` (or one value for all three) or `x`/`y`/`z` attributes with `default`.
fn parse_xyz(e: &Elem, default: f64) -> Result<[f64; 3], XmlError> {
    if let Some(v) = e.attr("value") {
        if e.attr("x").is_some() || e.attr("y").is_some() || e.attr("z").is_some() {
            return Err(invalid(
                &e.loc,
                format!("<{}>: cannot mix `value` and `x`/`y`/`z`", e.tag),
            ));
        }
        let t = values::tokens(v);
        return match t.len() {
            1 => Ok([parse_num(e, t[0])?; 3]),
            3 => Ok([
                parse_num(e, t[0])?,
                parse_num(e, t[1])?,
                parse_num(e, t[2])?,
            ]),
            n => Err(invalid(
                &e.loc,
                format!("<{}>: `value` must have 1 or 3 numbers, got {n}", e.tag),
            )),
        };
    }
    let mut out = [default; 3];
    for (k, a) in ["x", "y", "z"].iter().enumerate() {
        if let Some(v) = e.attr(a) {
            out[k] = parse_num(e, v)?;
        }
    }
    Ok(out)
}

fn parse_vec_str(e: &Elem, s: &str) -> Result<[f64; 3], XmlError> {
    let t = values::tokens(s);
    if t.len() != 3 {
        return Err(invalid(
            &e.loc,
            format!("<{}>: expected 3 values in \"{s}\", got {}", e.tag, t.len()),
        ));
    }
    Ok([
        parse_num(e, t[0])?,
        parse_num(e, t[1])?,
        parse_num(e, t[2])?,
    ])
}

fn check_attrs(e: &Elem, allowed: &[&str]) -> Result<(), XmlError> {
    match e.attrs.iter().find(|(k, _)| !allowed.contains(&k.as_str())) {
        Some((k, _)) => Err(invalid(
            &e.loc,
            format!(
                "<{}> has an unexpected attribute `{k}` (allowed: {})",
                e.tag,
                allowed.join(", ")
            ),
        )),
        None => Ok(()),
    }
}

/// A `<transform>`'s operations, each multiplied from the left.
fn parse_transform(e: &Elem) -> Result<Mat4, XmlError> {
    let mut m = values::IDENTITY;
    for op in &e.children {
        let step = match op.tag.as_str() {
            "translate" => {
                check_attrs(op, &["x", "y", "z", "value"])?;
                values::translate(parse_xyz(op, 0.0)?)
            }
            "scale" => {
                check_attrs(op, &["x", "y", "z", "value"])?;
                values::scale(parse_xyz(op, 1.0)?)
            }
            "rotate" => {
                check_attrs(op, &["x", "y", "z", "value", "angle"])?;
                let axis = parse_xyz(op, 0.0)?;
                let angle = parse_num(op, need(op, "angle")?)?;
                values::rotate(axis, angle).ok_or_else(|| {
                    invalid(
                        &op.loc,
                        "<rotate>: the axis must be non-zero and the angle finite",
                    )
                })?
            }
            "lookat" => {
                check_attrs(op, &["origin", "target", "up"])?;
                let origin = parse_vec_str(op, need(op, "origin")?)?;
                let target = parse_vec_str(op, need(op, "target")?)?;
                let up = match op.attr("up") {
                    Some(u) if !u.trim().is_empty() => parse_vec_str(op, u)?,
                    _ => [0.0; 3],
                };
                values::look_at(origin, target, up).ok_or_else(|| {
                    invalid(
                        &op.loc,
                        "invalid lookat transformation (origin equals target, or up is parallel to the view direction)",
                    )
                })?
            }
            "matrix" => {
                check_attrs(op, &["value"])?;
                let t = values::tokens(need(op, "value")?);
                let n = match t.len() {
                    16 => 4,
                    9 => 3,
                    k => {
                        return Err(invalid(
                            &op.loc,
                            format!("<matrix> must have 9 or 16 values, got {k}"),
                        ));
                    }
                };
                let mut mm = values::IDENTITY;
                for i in 0..n {
                    for j in 0..n {
                        mm[i][j] = parse_num(op, t[i * n + j])?;
                    }
                }
                if mm[3] != [0.0, 0.0, 0.0, 1.0] {
                    return Err(XmlError::Unsupported {
                        loc: op.loc.clone(),
                        message: format!(
                            "<matrix>: the last row {:?} makes a projective map; only affine transforms are supported",
                            mm[3]
                        ),
                    });
                }
                mm
            }
            other => {
                return Err(invalid(
                    &op.loc,
                    format!(
                        "unexpected <{other}> element inside <transform> (expected translate, rotate, scale, matrix or lookat)"
                    ),
                ));
            }
        };
        m = values::mul(&step, &m);
    }
    if m.iter().flatten().any(|x| !x.is_finite()) {
        return Err(invalid(&e.loc, "<transform> has non-finite entries"));
    }
    Ok(m)
}

const OBJECT_TAGS: [&str; 12] = [
    "bsdf",
    "emitter",
    "shape",
    "texture",
    "film",
    "sampler",
    "rfilter",
    "medium",
    "phase",
    "sensor",
    "integrator",
    "volume",
];

/// Reads an object element's parameters and nested objects.
fn collect<'e>(e: &'e Elem, ids: &Ids<'e>) -> Result<Obj<'e>, XmlError> {
    let mut props: Vec<Prop<'e>> = Vec::new();
    let mut objects = Vec::new();
    for c in &e.children {
        let name = || need(c, "name").map(str::to_string);
        let val = match c.tag.as_str() {
            "float" => {
                check_attrs(c, &["name", "value"])?;
                Val::Float(parse_num(c, need(c, "value")?)?)
            }
            "integer" => {
                check_attrs(c, &["name", "value"])?;
                let v = need(c, "value")?;
                Val::Int(v.trim().parse::<i64>().map_err(|_| {
                    invalid(&c.loc, format!("could not parse integer value \"{v}\""))
                })?)
            }
            "boolean" => {
                check_attrs(c, &["name", "value"])?;
                let v = need(c, "value")?;
                Val::Bool(match v.to_ascii_lowercase().as_str() {
                    "true" => true,
                    "false" => false,
                    _ => {
                        return Err(invalid(
                            &c.loc,
                            format!(
                                "could not parse boolean value \"{v}\" -- must be \"true\" or \"false\""
                            ),
                        ));
                    }
                })
            }
            "string" => {
                check_attrs(c, &["name", "value"])?;
                Val::Str(need(c, "value")?.to_string())
            }
            "rgb" => {
                check_attrs(c, &["name", "value"])?;
                let v = need(c, "value")?;
                let t = values::tokens(v);
                match t.len() {
                    1 => Val::Rgb([parse_num(c, t[0])?; 3]),
                    3 => Val::Rgb([
                        parse_num(c, t[0])?,
                        parse_num(c, t[1])?,
                        parse_num(c, t[2])?,
                    ]),
                    n => {
                        return Err(invalid(
                            &c.loc,
                            format!("<rgb> tag requires one or three values (got {n})"),
                        ));
                    }
                }
            }
            "spectrum" => {
                // A single value is a constant spectrum, exact in RGB; anything else is a
                // tabulated or file spectrum.
                match (c.attr("type"), c.attr("value").map(values::tokens)) {
                    (None, Some(t)) if t.len() == 1 && c.attr("filename").is_none() => {
                        Val::Rgb([parse_num(c, t[0])?; 3])
                    }
                    _ => Val::Spectrum,
                }
            }
            "point" | "vector" => {
                check_attrs(c, &["name", "value", "x", "y", "z"])?;
                Val::Vec3(parse_xyz(c, 0.0)?)
            }
            "transform" => {
                check_attrs(c, &["name"])?;
                Val::Transform(parse_transform(c)?)
            }
            "ref" => {
                check_attrs(c, &["name", "id"])?;
                let id = need(c, "id")?;
                match c.attr("name") {
                    Some(n) if !n.is_empty() && !ids.is_object_slot(n) => Val::Ref(id.to_string()),
                    _ => {
                        let target = ids.get(id).ok_or_else(|| {
                            invalid(&c.loc, format!("<ref id=\"{id}\">: no object has this id"))
                        })?;
                        objects.push(target);
                        continue;
                    }
                }
            }
            "texture" if c.attr("name").is_some() => Val::Texture(c),
            t if OBJECT_TAGS.contains(&t) => {
                objects.push(c);
                continue;
            }
            other => {
                return Err(XmlError::Unsupported {
                    loc: c.loc.clone(),
                    message: format!("element <{other}> is not supported inside <{}>", e.tag),
                });
            }
        };
        let name = name()?;
        if let Some(p) = props.iter().find(|p| p.name == name) {
            return Err(invalid(
                &c.loc,
                format!(
                    "parameter '{name}' is given twice (first at line {})",
                    p.loc.line
                ),
            ));
        }
        props.push(Prop {
            name,
            val,
            loc: c.loc.clone(),
            used: false,
        });
    }
    Ok(Obj {
        elem: e,
        kind: e.attr("type").unwrap_or("").to_string(),
        props,
        objects,
    })
}

/// Objects by `id` (and `<alias>`).
struct Ids<'e> {
    map: HashMap<String, &'e Elem>,
}

impl<'e> Ids<'e> {
    fn get(&self, id: &str) -> Option<&'e Elem> {
        self.map.get(id).copied()
    }

    /// Named `<ref>`s that stand for a nested object rather than a texture parameter.
    fn is_object_slot(&self, name: &str) -> bool {
        matches!(name, "bsdf" | "emitter" | "film" | "sampler" | "rfilter")
    }

    fn gather(e: &'e Elem, map: &mut HashMap<String, &'e Elem>) -> Result<(), XmlError> {
        for c in &e.children {
            if OBJECT_TAGS.contains(&c.tag.as_str())
                && let Some(id) = c.attr("id")
                && let Some(prev) = map.insert(id.to_string(), c)
            {
                {
                    return Err(invalid(
                        &c.loc,
                        format!("duplicate id '{id}' (first at {})", prev.loc),
                    ));
                }
            }
            if OBJECT_TAGS.contains(&c.tag.as_str()) {
                Self::gather(c, map)?;
            }
        }
        Ok(())
    }
}

/// The mapping state.
struct Builder<'e> {
    cx: Cx,
    ids: Ids<'e>,
    desc: SceneDesc,
    origins: Origins,
    /// Material index of each BSDF element already mapped (by address).
    bsdf_material: HashMap<usize, usize>,
    emitter_material: Vec<([f32; 3], usize)>,
    default_material: Option<usize>,
    names: HashSet<String>,
    camera: Option<CameraDesc>,
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// Translates the expanded `<scene>` into a description.
pub fn describe(root: &Elem, name: &str, lenient: bool) -> Result<Described, XmlError> {
    let mut map = HashMap::new();
    Ids::gather(root, &mut map)?;
    for c in root.children.iter().filter(|c| c.tag == "alias") {
        check_attrs(c, &["id", "as"])?;
        let (src, dst) = (need(c, "id")?, need(c, "as")?);
        if map.contains_key(dst) {
            return Err(invalid(
                &c.loc,
                format!("alias destination id \"{dst}\" already exists"),
            ));
        }
        let target = *map
            .get(src)
            .ok_or_else(|| invalid(&c.loc, format!("alias source id \"{src}\" not found")))?;
        map.insert(dst.to_string(), target);
    }
    let mut b = Builder {
        cx: Cx {
            lenient,
            warnings: Vec::new(),
            notes: Vec::new(),
        },
        ids: Ids { map },
        desc: SceneDesc {
            name: name.to_string(),
            camera: CameraDesc {
                position: [0.0; 3],
                forward: [0.0, 0.0, 1.0],
                up: [0.0, 1.0, 0.0],
                hfov_deg: 45.0,
                width: 768,
                height: 576,
            },
            materials: Vec::new(),
            meshes: Vec::new(),
            spheres: Vec::new(),
            lights: Vec::new(),
            render: RenderDesc::default(),
        },
        origins: Origins {
            root: Some(root.loc.clone()),
            ..Origins::default()
        },
        bsdf_material: HashMap::new(),
        emitter_material: Vec::new(),
        default_material: None,
        names: HashSet::new(),
        camera: None,
    };
    for c in &root.children {
        match c.tag.as_str() {
            "shape" => b.shape(c)?,
            // An area emitter with an id is a declaration: the shapes that `<ref>` it emit
            // (Mitsuba leaves an unreferenced one out too).
            "emitter" if c.attr("type") == Some("area") && c.attr("id").is_some() => {}
            "emitter" => b.emitter(c)?,
            "sensor" => b.sensor(c)?,
            "integrator" => b.integrator(c)?,
            // Declarations: used where referenced (an unreferenced one changes nothing).
            "bsdf" | "texture" | "alias" => {}
            "float" | "integer" | "boolean" | "string" | "rgb" | "spectrum" | "point"
            | "vector" | "transform" | "ref" => {
                b.cx.refuse(
                    &c.loc,
                    format!("a scene-level <{}> parameter is not supported", c.tag),
                    "nothing (it is ignored)".into(),
                )?;
            }
            other => {
                b.cx.refuse(
                    &c.loc,
                    format!("element <{other}> is not supported in a scene"),
                    "nothing (it is left out)".into(),
                )?;
            }
        }
    }
    match b.camera.take() {
        Some(c) => b.desc.camera = c,
        None => {
            return Err(XmlError::Invalid {
                loc: root.loc.clone(),
                message: "the scene has no <sensor type=\"perspective\">".into(),
            });
        }
    }
    Ok(Described {
        desc: b.desc,
        warnings: b.cx.warnings,
        notes: b.cx.notes,
        origins: b.origins,
    })
}

impl<'e> Builder<'e> {
    fn unique_name(&mut self, want: &str) -> String {
        let mut name = want.to_string();
        let mut k = 2;
        while self.names.contains(&name) {
            name = format!("{want}-{k}");
            k += 1;
        }
        self.names.insert(name.clone());
        name
    }

    fn push_material(
        &mut self,
        name: &str,
        kind: MaterialKind,
        loc: &Loc,
        element: String,
    ) -> usize {
        let name = self.unique_name(name);
        let i = self.desc.materials.len();
        self.desc.materials.push(MaterialDesc { name, kind });
        self.origins.add("materials", i, loc, element);
        i
    }

    /// The material of a BSDF element (mapped once per element).
    fn material(&mut self, e: &'e Elem) -> Result<usize, XmlError> {
        let key = e as *const Elem as usize;
        if let Some(&i) = self.bsdf_material.get(&key) {
            return Ok(i);
        }
        let kind = self.bsdf(e)?;
        let name = match e.attr("id") {
            Some(id) if !id.is_empty() => id.to_string(),
            _ => format!("bsdf-{}", self.desc.materials.len() + 1),
        };
        let label = format!("bsdf type '{}'", e.attr("type").unwrap_or(""));
        let i = self.push_material(&name, kind, &e.loc, label);
        self.bsdf_material.insert(key, i);
        Ok(i)
    }

    /// A BSDF element → the core model it maps to.
    fn bsdf(&mut self, e: &'e Elem) -> Result<MaterialKind, XmlError> {
        if e.tag != "bsdf" {
            return Err(invalid(
                &e.loc,
                format!("expected a <bsdf>, found <{}>", e.tag),
            ));
        }
        let mut o = collect(e, &self.ids)?;
        o.ignore(&["id"]);
        let cx = &mut self.cx;
        let kind = match o.kind.as_str() {
            "diffuse" => MaterialKind::Lambert {
                kd: f32x3(o.rgb(cx, "reflectance", [0.5; 3])?),
            },
            "twosided" => {
                let inner: Vec<&'e Elem> = std::mem::take(&mut o.objects);
                if inner.is_empty() || inner.len() > 2 {
                    return Err(invalid(
                        &e.loc,
                        format!(
                            "twosided needs one or two nested BSDFs, got {}",
                            inner.len()
                        ),
                    ));
                }
                o.finish(cx)?;
                let notes_before = self.cx.notes.len();
                let front = self.bsdf(inner[0])?;
                if inner.len() == 2 {
                    let back = self.bsdf(inner[1])?;
                    if back != front {
                        self.cx.refuse(
                            &inner[1].loc,
                            "twosided with a different BSDF on the back side is not supported"
                                .into(),
                            "the front BSDF".into(),
                        )?;
                    }
                }
                match front {
                    MaterialKind::Lambert { .. } | MaterialKind::Phong { .. } => self.cx.note(
                        "twosided: the core's Lambert and Phong are one-sided, so the back of a twosided surface renders black (exact where only front sides are seen and lit, e.g. a closed room)".into(),
                    ),
                    // The core's mirror reflects on both sides: a twosided conductor is
                    // exact, and the one-sided conductor's note (if new here) does not apply.
                    MaterialKind::Mirror if self.cx.notes.len() > notes_before => {
                        self.cx.notes.truncate(notes_before);
                    }
                    MaterialKind::Glass { .. } => self.cx.refuse(
                        &inner[0].loc,
                        "twosided: the nested BSDF transmits, and Mitsuba's twosided takes only BSDFs without transmission".into(),
                        "the nested BSDF".into(),
                    )?,
                    _ => {}
                }
                return Ok(front);
            }
            "conductor" | "roughconductor" => {
                let r0 = conductor_reflectance(&mut o, cx)?;
                let spec = o.rgb(cx, "specular_reflectance", [1.0; 3])?;
                let ks = [0, 1, 2].map(|c| r0[c] * spec[c]);
                if o.kind == "conductor" {
                    if ks.iter().any(|r| !(1.0 - 1e-6..=1.0 + 1e-6).contains(r)) {
                        cx.refuse(
                            &e.loc,
                            format!(
                                "conductor: reflectance at normal incidence {ks:.4?} is not 1; the core's mirror reflects 100 % (give material=\"none\" or eta 0, k 1)"
                            ),
                            "an ideal mirror (reflectance 1)".into(),
                        )?;
                    }
                    cx.note(
                        "conductor: an ideal mirror, reflectance 1 at every angle, reflecting on both sides".into(),
                    );
                    MaterialKind::Mirror
                } else {
                    let alpha = roughness(&mut o, cx)?;
                    distribution(&mut o, cx)?;
                    o.ignore(&["sample_visible"]);
                    cx.note(
                        "roughconductor: Phong lobe, ks = specular_reflectance × Fresnel reflectance at normal incidence, exponent 2/α² − 2".into(),
                    );
                    MaterialKind::Phong {
                        kd: [0.0; 3],
                        ks: f32x3(ks),
                        exponent: values::phong_exponent(alpha) as f32,
                    }
                }
            }
            "dielectric" | "thindielectric" | "roughdielectric" => {
                let int = ior(&mut o, "int_ior", 1.5046)?;
                let ext = ior(&mut o, "ext_ior", 1.000277)?;
                for p in ["specular_reflectance", "specular_transmittance"] {
                    let v = o.rgb(cx, p, [1.0; 3])?;
                    if v != [1.0; 3] {
                        cx.refuse(
                            &e.loc,
                            format!(
                                "{}: {p} {v:?} is not 1; the core's glass is lossless",
                                o.kind
                            ),
                            "1".into(),
                        )?;
                    }
                }
                match o.kind.as_str() {
                    "thindielectric" => cx.refuse(
                        &e.loc,
                        "thindielectric (a sheet with no refraction offset) is not supported: the core has no thin-sheet BSDF".into(),
                        "a smooth dielectric with the same indices (a refracting interface)".into(),
                    )?,
                    "roughdielectric" => {
                        let _ = roughness(&mut o, cx)?;
                        distribution(&mut o, cx)?;
                        o.ignore(&["sample_visible"]);
                        cx.refuse(
                            &e.loc,
                            "roughdielectric is not supported: the core's glass is smooth".into(),
                            "a smooth dielectric with the same indices".into(),
                        )?;
                    }
                    _ => {}
                }
                if !(int > 0.0 && ext > 0.0) {
                    return Err(invalid(
                        &e.loc,
                        format!(
                            "{}: indices of refraction must be > 0, got int_ior {int}, ext_ior {ext}",
                            o.kind
                        ),
                    ));
                }
                MaterialKind::Glass {
                    ior: (int / ext) as f32,
                }
            }
            "plastic" | "roughplastic" => {
                let int = ior(&mut o, "int_ior", 1.49)?;
                let ext = ior(&mut o, "ext_ior", 1.000277)?;
                if !(int > 0.0 && ext > 0.0) {
                    return Err(invalid(
                        &e.loc,
                        format!(
                            "{}: indices of refraction must be > 0, got int_ior {int}, ext_ior {ext}",
                            o.kind
                        ),
                    ));
                }
                let eta = int / ext;
                let rd = o.rgb(cx, "diffuse_reflectance", [0.5; 3])?;
                let rs = o.rgb(cx, "specular_reflectance", [1.0; 3])?;
                let nonlinear = o.boolean("nonlinear")?.unwrap_or(false);
                let alpha = if o.kind == "plastic" {
                    values::SMOOTH_PLASTIC_ALPHA
                } else {
                    let a = roughness(&mut o, cx)?;
                    distribution(&mut o, cx)?;
                    o.ignore(&["sample_visible"]);
                    a
                };
                let f0 = values::dielectric_f0(eta);
                let fdr = values::fresnel_diffuse_reflectance(1.0 / eta);
                let kd = rd.map(|r| {
                    let inner = if nonlinear { 1.0 - r * fdr } else { 1.0 - fdr };
                    r * (1.0 - f0) * (1.0 - f0) / (eta * eta * inner)
                });
                cx.note(format!(
                    "{}: Phong, kd = diffuse_reflectance·(1−F0)²/(η²(1−Fdr)), ks = specular_reflectance·F0, exponent 2/α² − 2{}",
                    o.kind,
                    if o.kind == "plastic" { " with α = 0.01" } else { "" }
                ));
                MaterialKind::Phong {
                    kd: f32x3(kd),
                    ks: f32x3(rs.map(|s| s * f0)),
                    exponent: values::phong_exponent(alpha) as f32,
                }
            }
            _ => {
                self.cx
                    .refuse_type(e, BSDF_TYPES, "diffuse, reflectance 0.5")?;
                return Ok(MaterialKind::Lambert { kd: [0.5; 3] });
            }
        };
        o.finish(&mut self.cx)?;
        Ok(kind)
    }

    fn default_material(&mut self, loc: &Loc) -> usize {
        if let Some(i) = self.default_material {
            return i;
        }
        let i = self.push_material(
            "default-diffuse",
            MaterialKind::Lambert { kd: [0.5; 3] },
            loc,
            "the default BSDF (diffuse 0.5)".into(),
        );
        self.default_material = Some(i);
        i
    }

    fn shape(&mut self, e: &'e Elem) -> Result<(), XmlError> {
        let mut o = collect(e, &self.ids)?;
        o.ignore(&["id"]);
        let label = o.label();
        let kind = o.kind.clone();
        if !SHAPE_TYPES.split(", ").any(|t| t == kind) {
            return self
                .cx
                .refuse_type(e, SHAPE_TYPES, "nothing (the shape is left out)");
        }
        let mut bsdfs = Vec::new();
        let mut emitters = Vec::new();
        for obj in std::mem::take(&mut o.objects) {
            match obj.tag.as_str() {
                "bsdf" => bsdfs.push(obj),
                "emitter" => emitters.push(obj),
                other => self.cx.refuse(
                    &obj.loc,
                    format!("{label}: a nested <{other}> is not supported"),
                    "nothing (it is left out)".into(),
                )?,
            }
        }
        for (k, what) in [("interior", "medium"), ("exterior", "medium")] {
            if let Some((_, loc)) = o.take(k) {
                self.cx.refuse(
                    &loc,
                    format!("{label}: {what} '{k}' is not supported (no participating media)"),
                    "vacuum".into(),
                )?;
            }
        }
        if bsdfs.len() > 1 {
            return Err(invalid(
                &bsdfs[1].loc,
                format!("{label}: only one BSDF can be given per shape"),
            ));
        }
        if emitters.len() > 1 {
            return Err(invalid(
                &emitters[1].loc,
                format!("{label}: only one emitter can be given per shape"),
            ));
        }
        let to_world = o.transform("to_world")?.unwrap_or(values::IDENTITY);
        let flip = o.boolean("flip_normals")?.unwrap_or(false);
        let material = match emitters.first() {
            Some(em) => self.area_material(em, bsdfs.first().copied(), &label, &e.loc)?,
            None => match bsdfs.first() {
                Some(b) => self.material(b)?,
                None => self.default_material(&e.loc),
            },
        };
        let material_name = self.desc.materials[material].name.clone();
        match kind.as_str() {
            "obj" | "ply" => {
                let filename = o.string("filename")?.ok_or_else(|| {
                    invalid(&e.loc, format!("{label}: needs <string name=\"filename\">"))
                })?;
                let face = o.boolean("face_normals")?.unwrap_or(false);
                o.ignore(&["flip_tex_coords"]);
                // Relative to the main file's directory, which the description's mesh
                // paths are relative to: Mitsuba resolves mesh file names when it
                // instantiates the shapes, after parsing, against the main file's
                // directory, also for shapes in included files (mitsuba-data's
                // `cbox-rgb.xml` names `meshes/…` from `fragments/shapes.xml`).
                let path = filename;
                let mesh = MeshDesc {
                    material: Some(material_name),
                    obj: (kind == "obj").then(|| path.clone()),
                    ply: (kind == "ply").then_some(path),
                    transform: (!values::is_identity(&to_world)).then_some(to_world),
                    shading_normals: Some(if face {
                        ShadingNormals::Face
                    } else {
                        ShadingNormals::Smooth
                    }),
                    flip_normals: flip,
                    ..MeshDesc::default()
                };
                self.push_mesh(mesh, &e.loc, label);
            }
            "rectangle" | "cube" | "disk" => {
                let local = match kind.as_str() {
                    "rectangle" => super::shapes::rectangle(),
                    "cube" => super::shapes::cube(),
                    _ => {
                        self.cx.note(format!(
                            "disk: a fan of {} triangles (area 1.0e-4 below the disk's)",
                            super::shapes::DISK_SEGMENTS
                        ));
                        super::shapes::disk()
                    }
                };
                let det = values::det3(&to_world);
                if !(det.is_finite() && det != 0.0) {
                    return Err(invalid(
                        &e.loc,
                        format!("{label}: to_world is singular (determinant {det})"),
                    ));
                }
                let reverse = (det < 0.0) != flip;
                let vertices: Vec<[f32; 3]> = local
                    .positions
                    .iter()
                    .map(|&p| f32x3(values::apply_point(&to_world, p)))
                    .collect();
                let triangles = local
                    .faces
                    .iter()
                    .map(|&[a, b, c]| if reverse { [a, c, b] } else { [a, b, c] })
                    .collect();
                let mesh = MeshDesc {
                    material: Some(material_name),
                    vertices,
                    triangles,
                    ..MeshDesc::default()
                };
                self.push_mesh(mesh, &e.loc, label);
            }
            _ => {
                // sphere
                let center = o.vec3("center")?.unwrap_or([0.0; 3]);
                let radius = o.float("radius")?.unwrap_or(1.0);
                let m = values::mul(
                    &to_world,
                    &values::mul(&values::translate(center), &values::scale([radius; 3])),
                );
                let cols = [0, 1, 2].map(|c| values::column(&m, c));
                let r = values::norm3(cols[0]);
                let uniform = cols
                    .iter()
                    .all(|c| (values::norm3(*c) - r).abs() <= 1e-5 * r)
                    && (0..3).all(|i| {
                        let (a, b) = (cols[i], cols[(i + 1) % 3]);
                        (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).abs() <= 1e-5 * r * r
                    });
                if !(r.is_finite() && r > 0.0) {
                    return Err(invalid(
                        &e.loc,
                        format!("{label}: expected a radius > 0, got {r}"),
                    ));
                }
                if !uniform {
                    return Err(XmlError::Unsupported {
                        loc: e.loc.clone(),
                        message: format!(
                            "{label}: to_world has a non-uniform scale or a shear (an ellipsoid); Mitsuba's sphere does not permit it either"
                        ),
                    });
                }
                self.cx.note(format!(
                    "sphere: an icosphere of {} levels ({} triangles), chord error below 1.2e-4 radii",
                    builtin::SVCM_SPHERE_LEVELS,
                    20u64 << (2 * builtin::SVCM_SPHERE_LEVELS)
                ));
                let i = self.desc.spheres.len();
                self.desc.spheres.push(SphereDesc {
                    center: f32x3(values::apply_point(&m, [0.0; 3])),
                    radius: r as f32,
                    material: material_name,
                    subdivisions: builtin::SVCM_SPHERE_LEVELS,
                    // A mirroring to_world (a negative radius) turns it inside out, as in
                    // Mitsuba.
                    inside: flip != (values::det3(&m) < 0.0),
                    cap: None,
                    lower_material: None,
                    bands: Vec::new(),
                });
                self.origins.add("spheres", i, &e.loc, label);
            }
        }
        o.finish(&mut self.cx)
    }

    fn push_mesh(&mut self, mesh: MeshDesc, loc: &Loc, label: String) {
        let i = self.desc.meshes.len();
        self.desc.meshes.push(mesh);
        self.origins.add("meshes", i, loc, label);
    }

    /// The emitter material of an emitting shape (its BSDF must be black).
    fn area_material(
        &mut self,
        em: &'e Elem,
        bsdf: Option<&'e Elem>,
        shape: &str,
        loc: &Loc,
    ) -> Result<usize, XmlError> {
        let mut o = collect(em, &self.ids)?;
        o.ignore(&["id"]);
        if o.kind != "area" {
            self.cx
                .refuse_type(em, "area", "nothing (the shape does not emit)")?;
            return match bsdf {
                Some(b) => self.material(b),
                None => Ok(self.default_material(loc)),
            };
        }
        let radiance = f32x3(o.rgb(&mut self.cx, "radiance", [1.0; 3])?);
        o.ignore(&["sampling_weight"]);
        o.finish(&mut self.cx)?;
        let black = match bsdf {
            None => false,
            Some(b) => matches!(self.bsdf(b)?, MaterialKind::Lambert { kd } if kd == [0.0; 3]),
        };
        if !black {
            let what = match bsdf {
                None => "the default BSDF (diffuse 0.5)".to_string(),
                Some(b) => format!("a bsdf type '{}'", b.attr("type").unwrap_or("")),
            };
            self.cx.refuse(
                &em.loc,
                format!(
                    "{shape}: an area emitter on a shape with {what}: the core's emitters do not reflect (give the shape <bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0\"/></bsdf>)"
                ),
                "a black BSDF".into(),
            )?;
        }
        if let Some(&(_, i)) = self.emitter_material.iter().find(|(r, _)| *r == radiance) {
            return Ok(i);
        }
        let n = self.emitter_material.len() + 1;
        let i = self.push_material(
            &format!("emitter-{n}"),
            MaterialKind::Emitter { radiance },
            &em.loc,
            "emitter type 'area'".into(),
        );
        self.emitter_material.push((radiance, i));
        Ok(i)
    }

    fn emitter(&mut self, e: &'e Elem) -> Result<(), XmlError> {
        let mut o = collect(e, &self.ids)?;
        o.ignore(&["id", "sampling_weight"]);
        let label = o.label();
        let light = match o.kind.as_str() {
            "point" => {
                let intensity = o.rgb(&mut self.cx, "intensity", [1.0; 3])?;
                let position = o.vec3("position")?;
                let to_world = o.transform("to_world")?;
                let p = match (position, to_world) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            &e.loc,
                            format!("{label}: give either 'position' or 'to_world', not both"),
                        ));
                    }
                    (Some(p), None) => p,
                    (None, Some(m)) => values::apply_point(&m, [0.0; 3]),
                    (None, None) => [0.0; 3],
                };
                LightDesc::Point {
                    position: f32x3(p),
                    intensity: f32x3(intensity),
                }
            }
            "directional" => {
                let irradiance = o.rgb(&mut self.cx, "irradiance", [1.0; 3])?;
                let direction = o.vec3("direction")?;
                let to_world = o.transform("to_world")?;
                let d = match (direction, to_world) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            &e.loc,
                            format!("{label}: give either 'direction' or 'to_world', not both"),
                        ));
                    }
                    (Some(d), None) => d,
                    (None, Some(m)) => values::apply_vector(&m, [0.0, 0.0, 1.0]),
                    (None, None) => [0.0, 0.0, 1.0],
                };
                LightDesc::Directional {
                    direction: f32x3(d),
                    irradiance: f32x3(irradiance),
                }
            }
            "constant" => LightDesc::Environment {
                radiance: f32x3(o.rgb(&mut self.cx, "radiance", [1.0; 3])?),
            },
            "area" => {
                return Err(invalid(
                    &e.loc,
                    "an area emitter must be nested in a <shape>",
                ));
            }
            _ => {
                return self
                    .cx
                    .refuse_type(e, EMITTER_TYPES, "nothing (the emitter is left out)");
            }
        };
        o.finish(&mut self.cx)?;
        let i = self.desc.lights.len();
        self.desc.lights.push(light);
        self.origins.add("lights", i, &e.loc, label);
        Ok(())
    }

    fn sensor(&mut self, e: &'e Elem) -> Result<(), XmlError> {
        if self.camera.is_some() {
            return self.cx.refuse(
                &e.loc,
                "a second <sensor> is not supported (bdpm renders one camera)".into(),
                "the first sensor".into(),
            );
        }
        let mut o = collect(e, &self.ids)?;
        o.ignore(&["id", "shutter_open", "shutter_close"]);
        let label = o.label();
        if o.kind != "perspective" {
            return Err(XmlError::UnsupportedType {
                loc: e.loc.clone(),
                element: "sensor".into(),
                kind: o.kind.clone(),
                supported: SENSOR_TYPES.into(),
            });
        }
        let mut width = 768i64;
        let mut height = 576i64;
        let mut rfilter_seen = false;
        for obj in std::mem::take(&mut o.objects) {
            match obj.tag.as_str() {
                "film" => {
                    let mut f = collect(obj, &self.ids)?;
                    f.ignore(&[
                        "id",
                        "pixel_format",
                        "component_format",
                        "file_format",
                        "banner",
                        "compensate",
                        "sample_border",
                    ]);
                    if f.kind != "hdrfilm" {
                        self.cx.refuse_type(obj, "hdrfilm", "an RGB film")?;
                    }
                    width = f.int("width")?.unwrap_or(768);
                    height = f.int("height")?.unwrap_or(576);
                    let cw = f.int("crop_width")?.unwrap_or(width);
                    let ch = f.int("crop_height")?.unwrap_or(height);
                    let cx0 = f.int("crop_offset_x")?.unwrap_or(0);
                    let cy0 = f.int("crop_offset_y")?.unwrap_or(0);
                    if (cw, ch, cx0, cy0) != (width, height, 0, 0) {
                        self.cx.refuse(
                            &obj.loc,
                            "hdrfilm: a crop window is not supported".into(),
                            "the full frame".into(),
                        )?;
                    }
                    for r in std::mem::take(&mut f.objects) {
                        if r.tag != "rfilter" {
                            self.cx.refuse(
                                &r.loc,
                                format!("film: a nested <{}> is not supported", r.tag),
                                "nothing (it is left out)".into(),
                            )?;
                            continue;
                        }
                        rfilter_seen = true;
                        let mut rf = collect(r, &self.ids)?;
                        if rf.kind == "box" {
                            rf.ignore(&["id"]);
                            rf.finish(&mut self.cx)?;
                        } else {
                            self.cx.refuse_type(r, "box", "a box filter")?;
                        }
                    }
                    f.finish(&mut self.cx)?;
                }
                "sampler" => {
                    let mut s = collect(obj, &self.ids)?;
                    s.ignore(&["id", "seed", "jitter", "scramble"]);
                    if !SAMPLER_TYPES.split(", ").any(|t| t == s.kind) {
                        self.cx.refuse_type(obj, SAMPLER_TYPES, "independent")?;
                    }
                    if let Some(n) = s.int("sample_count")? {
                        if !(1..=u32::MAX as i64).contains(&n) {
                            return Err(invalid(
                                &obj.loc,
                                format!("sampler: sample_count {n}: expected at least 1"),
                            ));
                        }
                        self.desc.render.iterations = n as u32;
                    }
                    s.finish(&mut self.cx)?;
                }
                other => self.cx.refuse(
                    &obj.loc,
                    format!("{label}: a nested <{other}> is not supported"),
                    "nothing (it is left out)".into(),
                )?,
            }
        }
        if !rfilter_seen {
            self.cx.note(
                "film: no rfilter given (Mitsuba's default is a Gaussian); bdpm uses a box filter"
                    .into(),
            );
        }
        if !(1..=16384).contains(&width) || !(1..=16384).contains(&height) {
            return Err(invalid(
                &e.loc,
                format!("hdrfilm: {width}×{height} pixels; expected 1..=16384 each"),
            ));
        }
        let aspect = width as f64 / height as f64;
        let fov = o.float("fov")?;
        let axis = o.string("fov_axis")?;
        let focal = o.take("focal_length");
        let hfov = match (fov, focal) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    &e.loc,
                    "give either a focal length ('focal_length') or a field of view ('fov')",
                ));
            }
            (Some(fov), None) => {
                let axis = axis.unwrap_or_else(|| "x".into()).to_ascii_lowercase();
                let axis = match axis.as_str() {
                    "smaller" => if aspect > 1.0 { "y" } else { "x" }.to_string(),
                    "larger" => if aspect > 1.0 { "x" } else { "y" }.to_string(),
                    _ => axis,
                };
                hfov_from(fov, &axis, aspect).ok_or_else(|| {
                    invalid(
                        &e.loc,
                        format!(
                            "fov_axis '{axis}': must be one of 'smaller', 'larger', 'diagonal', 'x' or 'y'"
                        ),
                    )
                })?
            }
            (None, focal) => {
                let text = match focal {
                    None => "50mm".to_string(),
                    Some((Val::Str(s), _)) => s,
                    Some((Val::Float(x), _)) => x.to_string(),
                    Some((v, loc)) => {
                        return Err(o.wrong("focal_length", &v, loc, "a string such as \"50mm\""));
                    }
                };
                let value = values::parse_f64(text.trim_end_matches("mm")).filter(|v| *v > 0.0).ok_or_else(|| {
                    invalid(&e.loc, format!("could not parse the focal length \"{text}\" (must be of the form <x>mm)"))
                })?;
                let fov = 2.0
                    * ((36.0f64 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * value))
                        .atan()
                        .to_degrees();
                hfov_from(fov, "diagonal", aspect).unwrap_or(fov)
            }
        };
        if !(hfov > 0.0 && hfov < 180.0) {
            return Err(invalid(
                &e.loc,
                format!("the horizontal field of view must be in (0, 180) degrees, got {hfov}"),
            ));
        }
        for p in ["principal_point_offset_x", "principal_point_offset_y"] {
            if let Some(v) = o.float(p)?
                && v != 0.0
            {
                self.cx.refuse(
                    &e.loc,
                    format!("{label}: {p} {v} (an off-centre principal point) is not supported"),
                    "0".into(),
                )?;
            }
        }
        for p in ["near_clip", "far_clip"] {
            if let Some(v) = o.float(p)? {
                self.cx.note(format!(
                    "sensor: {p} {v} is not applied (the core's pinhole has no clip planes)"
                ));
            }
        }
        // Mitsuba's perspective sensor reads `focus_distance` (its projective-camera base
        // does) and renders a pinhole all the same: exact.
        if let Some(v) = o.float("focus_distance")?
            && !(v.is_finite() && v > 0.0)
        {
            return Err(invalid(
                &e.loc,
                format!("{label}: focus_distance {v}: expected a finite distance > 0"),
            ));
        }
        let m = o.transform("to_world")?.unwrap_or(values::IDENTITY);
        let cols = [0, 1, 2].map(|c| values::column(&m, c));
        let rigid = cols.iter().all(|c| (values::norm3(*c) - 1.0).abs() <= 1e-4)
            && (0..3).all(|i| {
                let (a, b) = (cols[i], cols[(i + 1) % 3]);
                (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).abs() <= 1e-4
            });
        if !rigid {
            return Err(XmlError::Unsupported {
                loc: e.loc.clone(),
                message: format!(
                    "{label}: to_world must be a rotation and translation (no scale or shear, as in Mitsuba)"
                ),
            });
        }
        if values::det3(&m) < 0.0 {
            return Err(XmlError::Unsupported {
                loc: e.loc.clone(),
                message: format!("{label}: to_world mirrors the image (negative determinant)"),
            });
        }
        o.finish(&mut self.cx)?;
        self.camera = Some(CameraDesc {
            position: f32x3([m[0][3], m[1][3], m[2][3]]),
            forward: f32x3(cols[2]),
            up: f32x3(cols[1]),
            hfov_deg: hfov as f32,
            width: width as u32,
            height: height as u32,
        });
        Ok(())
    }

    fn integrator(&mut self, e: &'e Elem) -> Result<(), XmlError> {
        let mut o = collect(e, &self.ids)?;
        o.ignore(&["id", "rr_depth"]);
        if !INTEGRATOR_TYPES.split(", ").any(|t| t == o.kind) {
            return self
                .cx
                .refuse_type(e, INTEGRATOR_TYPES, "full global illumination (as path)");
        }
        if let Some(d) = o.int("max_depth")?
            && d != -1
        {
            self.cx.refuse(
                &e.loc,
                format!(
                    "integrator: max_depth {d} truncates paths; bdpm renders paths of unbounded length (max_depth -1)"
                ),
                "max_depth -1".into(),
            )?;
        }
        if o.boolean("hide_emitters")?.unwrap_or(false) {
            self.cx.refuse(
                &e.loc,
                "integrator: hide_emitters is not supported".into(),
                "visible emitters".into(),
            )?;
        }
        o.finish(&mut self.cx)
    }
}

/// The horizontal field of view of `fov` degrees along `axis` (`x`, `y`, `diagonal`).
fn hfov_from(fov: f64, axis: &str, aspect: f64) -> Option<f64> {
    let half = (0.5 * fov).to_radians().tan();
    match axis {
        "x" => Some(fov),
        "y" => Some((2.0 * (half * aspect).atan()).to_degrees()),
        "diagonal" => {
            let diagonal = 2.0 * half;
            let width = diagonal / (1.0 + 1.0 / (aspect * aspect)).sqrt();
            Some((2.0 * (width * 0.5).atan()).to_degrees())
        }
        _ => None,
    }
}

/// An index of refraction: a float or one of Mitsuba's names.
fn ior(o: &mut Obj, name: &str, default: f64) -> Result<f64, XmlError> {
    match o.take(name) {
        None => Ok(default),
        Some((Val::Float(x), _)) => Ok(x),
        Some((Val::Int(x), _)) => Ok(x as f64),
        Some((Val::Str(s), loc)) => values::named_ior(&s).ok_or_else(|| {
            invalid(
                &loc,
                format!(
                    "'{s}' is not one of Mitsuba's named indices of refraction ({})",
                    values::IOR_TABLE
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        }),
        Some((v, loc)) => Err(o.wrong(name, &v, loc, "a float or a material name")),
    }
}

/// The RGB reflectance at normal incidence of a conductor's `eta`/`k` or `material`.
fn conductor_reflectance(o: &mut Obj, cx: &mut Cx) -> Result<[f64; 3], XmlError> {
    let material = match o.take("material") {
        None => None,
        Some((Val::Str(s), loc)) => Some((s, loc)),
        Some((v, loc)) => return Err(o.wrong("material", &v, loc, "a string")),
    };
    let has_eta = o.has("eta");
    match material {
        Some((m, loc)) if m != "none" && !has_eta => {
            if o.has("k") {
                return Err(invalid(
                    &loc,
                    format!(
                        "{}: give `k` together with `eta`, not with `material`",
                        o.label()
                    ),
                ));
            }
            match values::named_conductor(&m) {
                Some((eta, k)) => Ok([0, 1, 2].map(|c| values::conductor_f0(eta[c], k[c]))),
                None => Err(invalid(
                    &loc,
                    format!(
                        "{}: '{m}' is not one of Mitsuba's named conductors ({}, none)",
                        o.label(),
                        values::CONDUCTOR_TABLE
                            .iter()
                            .map(|(n, _, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )),
            }
        }
        _ => {
            let eta = o.rgb(cx, "eta", [0.0; 3])?;
            let k = o.rgb(cx, "k", [1.0; 3])?;
            Ok([0, 1, 2].map(|c| values::conductor_f0(eta[c], k[c])))
        }
    }
}

/// `alpha`, or equal `alpha_u`/`alpha_v` (anisotropy is outside the subset: lenient, their
/// mean).
fn roughness(o: &mut Obj, cx: &mut Cx) -> Result<f64, XmlError> {
    let loc = o.elem.loc.clone();
    if o.has("alpha_u") || o.has("alpha_v") {
        let u = o.scalar(cx, "alpha_u", 0.1)?;
        let v = o.scalar(cx, "alpha_v", 0.1)?;
        if u != v {
            cx.refuse(
                &loc,
                format!(
                    "{}: anisotropic roughness (alpha_u {u} ≠ alpha_v {v}) is not supported",
                    o.label()
                ),
                format!("alpha {}", 0.5 * (u + v)),
            )?;
        }
        return Ok(0.5 * (u + v));
    }
    let a = o.scalar(cx, "alpha", 0.1)?;
    if !(a.is_finite() && a >= 0.0) {
        return Err(invalid(
            &loc,
            format!("{}: alpha {a}: expected a finite roughness ≥ 0", o.label()),
        ));
    }
    Ok(a)
}

fn distribution(o: &mut Obj, cx: &mut Cx) -> Result<(), XmlError> {
    if let Some(d) = o.string("distribution")? {
        let d = d.to_ascii_lowercase();
        if d != "beckmann" && d != "ggx" {
            return Err(invalid(
                &o.elem.loc,
                format!("invalid distribution \"{d}\", must be \"beckmann\" or \"ggx\""),
            ));
        }
        if d == "ggx" {
            cx.note("ggx roughness: mapped by the same α → Phong rule as Beckmann".into());
        }
    }
    Ok(())
}
