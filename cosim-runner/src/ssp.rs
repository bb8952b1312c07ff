//! Reading an SSP 1.0 package (`.ssp`: a zip with `SystemStructure.ssd`, the FMUs and
//! parameter sets `.ssv`) — the subset our systems use, which is also what fmpy 0.3.32's
//! `fmpy.ssp` reads: one flat system of FMU components, their connectors, connections
//! between component connectors, and parameter bindings whose values live in `.ssv` files
//! (or inline). Anything outside that subset that would change the meaning of the system
//! (nested systems, system-level connectors, transformations on connections, parameter
//! mappings) is refused with a message, never ignored.
//!
//! The master algorithm and the communication step are not part of SSP 1.0's system
//! structure: they are read from the system annotation `org.memscosim.master`:
//! `<mc:Master algorithm="spec|jacobi" stepSize="…"><mc:Feedthrough component="…"/>…`.
use std::collections::HashMap;
use std::io::{Cursor, Read};
use std::path::Path;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// The annotation type that carries the master's settings.
pub const MASTER_ANNOTATION: &str = "org.memscosim.master";

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    Input,
    Output,
    Parameter,
    CalculatedParameter,
    Inout,
}

#[derive(Clone, Debug)]
pub struct Connector {
    pub name: String,
    pub kind: Kind,
}

#[derive(Clone, Debug)]
pub struct Component {
    pub name: String,
    /// path of the FMU inside the package, e.g. `resources/PiezoStagePlant.fmu`
    pub source: String,
    pub connectors: Vec<Connector>,
}

#[derive(Clone, Debug)]
pub struct Connection {
    pub start_element: Option<String>,
    pub start_connector: String,
    pub end_element: Option<String>,
    pub end_connector: String,
}

/// One value of a parameter set, as written (typed by the `.ssv` element).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

#[derive(Clone, Debug)]
pub struct Parameter {
    /// `<component>.<variable>` (a system-level binding) — prefixes are applied on reading
    pub name: String,
    pub value: Value,
}

/// The master's settings from the `org.memscosim.master` annotation.
#[derive(Clone, Debug, Default)]
pub struct MasterSettings {
    pub algorithm: Option<String>,
    pub step_size: Option<f64>,
    /// components whose outputs depend directly on their inputs (no step in between)
    pub feedthrough: Vec<String>,
}

#[derive(Clone, Debug)]
pub struct System {
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    pub parameters: Vec<Parameter>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub master: MasterSettings,
}

/// An opened package: the system and the archive's files.
pub struct Package {
    pub system: System,
    files: HashMap<String, Vec<u8>>,
}

impl std::fmt::Debug for Package {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Package {{ system: {:?}, files: {:?} }}", self.system.name, self.files.keys().collect::<Vec<_>>())
    }
}

impl Package {
    pub fn open(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut zip = zip::ZipArchive::new(Cursor::new(bytes))
            .map_err(|e| format!("{}: not a zip archive: {e}", path.display()))?;
        let mut files = HashMap::new();
        for i in 0..zip.len() {
            let mut f = zip.by_index(i).map_err(|e| format!("{}: entry {i}: {e}", path.display()))?;
            if f.is_dir() {
                continue;
            }
            let mut buf = Vec::with_capacity(f.size() as usize);
            f.read_to_end(&mut buf).map_err(|e| format!("{}: {}: {e}", path.display(), f.name()))?;
            files.insert(f.name().to_owned(), buf);
        }
        let ssd =
            files.get("SystemStructure.ssd").ok_or_else(|| format!("{}: no SystemStructure.ssd", path.display()))?;
        let ssd = std::str::from_utf8(ssd).map_err(|e| format!("SystemStructure.ssd is not UTF-8: {e}"))?;
        let system = parse_ssd(ssd, &|src: &str| {
            let b = files.get(src).ok_or_else(|| format!("parameter set {src} is not in the package"))?;
            String::from_utf8(b.clone()).map_err(|e| format!("{src} is not UTF-8: {e}"))
        })?;
        Ok(Package { system, files })
    }

    /// The bytes of a file of the archive (an FMU, a parameter set).
    pub fn file(&self, name: &str) -> Result<&[u8], String> {
        self.files.get(name).map(|v| v.as_slice()).ok_or_else(|| format!("{name} is not in the package"))
    }
}

fn attrs(e: &BytesStart) -> Result<HashMap<String, String>, String> {
    let mut m = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| format!("bad attribute: {err}"))?;
        let key = String::from_utf8_lossy(a.key.local_name().as_ref()).into_owned();
        let v = a.unescape_value().map_err(|err| format!("bad attribute value: {err}"))?.into_owned();
        m.insert(key, v);
    }
    Ok(m)
}

fn local(e: &BytesStart) -> String {
    String::from_utf8_lossy(e.local_name().as_ref()).into_owned()
}

fn num(m: &HashMap<String, String>, k: &str) -> Result<Option<f64>, String> {
    m.get(k).map(|s| s.trim().parse::<f64>().map_err(|e| format!("attribute {k}={s:?}: {e}"))).transpose()
}

fn kind_of(s: &str) -> Result<Kind, String> {
    Ok(match s {
        "input" => Kind::Input,
        "output" => Kind::Output,
        "parameter" => Kind::Parameter,
        "calculatedParameter" => Kind::CalculatedParameter,
        "inout" => Kind::Inout,
        other => return Err(format!("connector kind {other:?} is not one of SSP 1.0's")),
    })
}

/// Parses `SystemStructure.ssd`; `load` returns the text of a referenced `.ssv`.
pub fn parse_ssd(xml: &str, load: &dyn Fn(&str) -> Result<String, String>) -> Result<System, String> {
    let mut r = Reader::from_str(xml);
    r.config_mut().trim_text(true);
    let mut stack: Vec<String> = Vec::new();
    let mut sys = System {
        name: String::new(),
        components: Vec::new(),
        connections: Vec::new(),
        parameters: Vec::new(),
        start_time: 0.0,
        stop_time: None,
        master: MasterSettings::default(),
    };
    let mut systems = 0usize;
    let mut in_master = false;
    // prefix of the ParameterBinding being read (component name for component bindings)
    let mut binding_prefix = String::new();
    let mut inline_ssv = String::new();
    let mut inline_depth: Option<usize> = None;
    loop {
        let ev = r.read_event().map_err(|e| format!("SystemStructure.ssd at byte {}: {e}", r.buffer_position()))?;
        let (e, empty) = match &ev {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(_) => {
                let name = stack.pop().unwrap_or_default();
                if name == "Annotation" {
                    in_master = false;
                }
                if let Some(d) = inline_depth {
                    if stack.len() == d {
                        inline_ssv.push_str("</ssv:ParameterSet>");
                        sys.parameters.extend(parse_ssv(&inline_ssv, &binding_prefix)?);
                        inline_ssv.clear();
                        inline_depth = None;
                    } else {
                        inline_ssv.push_str(&format!("</ssv:{name}>"));
                    }
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let Some(e) = e else { continue };
        let name = local(&e);
        let a = attrs(&e)?;
        let parent = stack.last().map(String::as_str).unwrap_or("");
        let in_component = stack.iter().any(|s| s == "Component");
        if inline_depth.is_some() {
            // re-serialise the inline parameter set for parse_ssv
            inline_ssv.push('<');
            inline_ssv.push_str(&format!("ssv:{name}"));
            for (k, v) in &a {
                inline_ssv.push_str(&format!(
                    " {k}=\"{}\"",
                    v.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;")
                ));
            }
            inline_ssv.push_str(if empty { "/>" } else { ">" });
        }
        match name.as_str() {
            "SystemStructureDescription" => {}
            "System" => {
                systems += 1;
                if systems > 1 {
                    return Err("nested systems are not supported: the runner couples one flat system of FMUs".into());
                }
                sys.name = a.get("name").cloned().unwrap_or_default();
            }
            "DefaultExperiment" => {
                sys.start_time = num(&a, "startTime")?.unwrap_or(0.0);
                sys.stop_time = num(&a, "stopTime")?;
            }
            "Component" => {
                let ty = a.get("type").map(String::as_str).unwrap_or("application/x-fmu-sharedlibrary");
                if ty != "application/x-fmu-sharedlibrary" {
                    return Err(format!("component {:?}: type {ty:?} is not an FMU", a.get("name")));
                }
                sys.components.push(Component {
                    name: a.get("name").cloned().ok_or("a Component without a name")?,
                    source: a.get("source").cloned().ok_or("a Component without a source")?,
                    connectors: Vec::new(),
                });
            }
            "Connector" if parent == "Connectors" => {
                let c = Connector {
                    name: a.get("name").cloned().ok_or("a Connector without a name")?,
                    kind: kind_of(a.get("kind").map(String::as_str).unwrap_or(""))?,
                };
                if in_component {
                    sys.components.last_mut().ok_or("connector outside a component")?.connectors.push(c);
                } else {
                    return Err(format!(
                        "system-level connector {:?}: the runner's systems are closed (the drive is a component)",
                        c.name
                    ));
                }
            }
            "Connection" => sys.connections.push(Connection {
                start_element: a.get("startElement").cloned(),
                start_connector: a.get("startConnector").cloned().ok_or("a Connection without startConnector")?,
                end_element: a.get("endElement").cloned(),
                end_connector: a.get("endConnector").cloned().ok_or("a Connection without endConnector")?,
            }),
            "LinearTransformation"
            | "BooleanMappingTransformation"
            | "IntegerMappingTransformation"
            | "EnumerationMappingTransformation"
                if stack.iter().any(|s| s == "Connection") =>
            {
                return Err(format!("{name} on a connection is not supported"));
            }
            "ParameterMapping" => return Err("parameter mappings (.ssm) are not supported".into()),
            "ParameterBinding" => {
                binding_prefix = if in_component {
                    let c = sys.components.last().ok_or("binding outside a component")?;
                    format!("{}.", c.name)
                } else {
                    String::new()
                };
                if let Some(p) = a.get("prefix") {
                    binding_prefix.push_str(p);
                }
                if let Some(src) = a.get("source") {
                    let text = load(src)?;
                    sys.parameters.extend(parse_ssv(&text, &binding_prefix)?);
                }
            }
            "ParameterSet" if parent == "ParameterValues" && !empty => {
                inline_depth = Some(stack.len());
                inline_ssv = String::from(
                    "<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\">",
                );
            }
            "Annotation" if a.get("type").map(String::as_str) == Some(MASTER_ANNOTATION) => in_master = true,
            "Master" if in_master => {
                sys.master.algorithm = a.get("algorithm").cloned();
                sys.master.step_size = num(&a, "stepSize")?;
            }
            "Feedthrough" if in_master => {
                sys.master.feedthrough.push(a.get("component").cloned().ok_or("mc:Feedthrough without a component")?);
            }
            _ => {}
        }
        if !empty {
            stack.push(name);
        }
    }
    if systems == 0 {
        return Err("SystemStructure.ssd has no System".into());
    }
    Ok(sys)
}

/// Parses a `.ssv` parameter set; every name gets `prefix` in front.
pub fn parse_ssv(xml: &str, prefix: &str) -> Result<Vec<Parameter>, String> {
    let mut r = Reader::from_str(xml);
    r.config_mut().trim_text(true);
    let mut out = Vec::new();
    let mut current: Option<String> = None;
    loop {
        match r.read_event().map_err(|e| format!("parameter set at byte {}: {e}", r.buffer_position()))? {
            Event::Start(e) | Event::Empty(e) => {
                let name = local(&e);
                let a = attrs(&e)?;
                match name.as_str() {
                    "Parameter" => current = Some(a.get("name").cloned().ok_or("a Parameter without a name")?),
                    "Real" | "Integer" | "Boolean" | "String" => {
                        let Some(p) = current.clone() else { continue };
                        let s = a.get("value").cloned().ok_or_else(|| format!("parameter {p}: no value"))?;
                        let value = match name.as_str() {
                            "Real" => Value::Real(s.trim().parse().map_err(|e| format!("parameter {p} = {s:?}: {e}"))?),
                            "Integer" => {
                                Value::Integer(s.trim().parse().map_err(|e| format!("parameter {p} = {s:?}: {e}"))?)
                            }
                            "Boolean" => Value::Boolean(match s.trim() {
                                "true" | "1" => true,
                                "false" | "0" => false,
                                other => return Err(format!("parameter {p}: {other:?} is not an xs:boolean")),
                            }),
                            _ => Value::String(s),
                        };
                        out.push(Parameter { name: format!("{prefix}{p}"), value });
                    }
                    "Enumeration" | "Binary" => {
                        return Err(format!("parameter {:?}: {name} values are not supported", current));
                    }
                    _ => {}
                }
            }
            Event::End(e) if e.local_name().as_ref() == b"Parameter" => current = None,
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="t">
  <ssd:System name="sys">
    <ssd:Elements>
      <ssd:Component name="src" source="resources/DriveSource.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors><ssd:Connector name="u" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>
            <ssv:Parameter name="amplitude"><ssv:Real value="1.5"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="sink" source="resources/X.fmu">
        <ssd:Connectors><ssd:Connector name="x" kind="input"/></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections><ssd:Connection startElement="src" startConnector="u" endElement="sink" endConnector="x"/></ssd:Connections>
    <ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv"/></ssd:ParameterBindings>
    <ssd:Annotations><ssc:Annotation type="org.memscosim.master">
      <mc:Master xmlns:mc="urn:memscosim:master" algorithm="spec" stepSize="1.6e-6"><mc:Feedthrough component="sink"/></mc:Master>
    </ssc:Annotation></ssd:Annotations>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.01"/>
</ssd:SystemStructureDescription>"#;

    const SSV: &str = r#"<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">
  <ssv:Parameters>
    <ssv:Parameter name="src.seed"><ssv:Integer value="7"/></ssv:Parameter>
    <ssv:Parameter name="sink.on"><ssv:Boolean value="false"/></ssv:Parameter>
    <ssv:Parameter name="sink.model"><ssv:String value="scanner_ch5"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>"#;

    #[test]
    fn reads_components_connections_parameters_and_the_master() {
        let s = parse_ssd(SSD, &|src| if src == "resources/p.ssv" { Ok(SSV.to_owned()) } else { Err(src.to_owned()) })
            .expect("parse");
        assert_eq!(s.name, "sys");
        assert_eq!(s.components.len(), 2);
        assert_eq!(s.components[0].connectors[0].kind, Kind::Output);
        assert_eq!(s.connections[0].end_element.as_deref(), Some("sink"));
        assert_eq!(s.stop_time, Some(0.01));
        assert_eq!(s.master.step_size, Some(1.6e-6));
        assert_eq!(s.master.feedthrough, vec!["sink".to_owned()]);
        let p: Vec<(String, Value)> = s.parameters.iter().map(|p| (p.name.clone(), p.value.clone())).collect();
        assert_eq!(
            p,
            vec![
                ("src.amplitude".to_owned(), Value::Real(1.5)),
                ("src.seed".to_owned(), Value::Integer(7)),
                ("sink.on".to_owned(), Value::Boolean(false)),
                ("sink.model".to_owned(), Value::String("scanner_ch5".into())),
            ]
        );
    }

    #[test]
    fn refuses_what_would_change_the_meaning() {
        let nested = SSD.replace("<ssd:Elements>", "<ssd:Elements><ssd:System name=\"inner\"/>");
        assert!(parse_ssd(&nested, &|_| Ok(SSV.to_owned())).expect_err("nested").contains("nested"));
        let lt = SSD.replace(
            "endConnector=\"x\"/>",
            "endConnector=\"x\"><ssc:LinearTransformation factor=\"2\"/></ssd:Connection>",
        );
        assert!(parse_ssd(&lt, &|_| Ok(SSV.to_owned())).expect_err("transformation").contains("LinearTransformation"));
        let bad = SSV.replace("value=\"false\"", "value=\"maybe\"");
        assert!(parse_ssd(SSD, &|_| Ok(bad.clone())).expect_err("boolean").contains("sink.on"));
    }
}
