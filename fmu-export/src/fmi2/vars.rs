//! The variable table: the one place an FMU declares its interface.
//!
//! Each entry names a variable, its causality, variability, start value, unit and bounds, and
//! the accessor functions that read and write it in the model struct. Value references are
//! assigned by position among the variables of the same type (the first Real is 0, the first
//! Integer is 0, ...), so they cannot drift from the table; the model description and the GUID
//! are generated from the same table.

/// FMI 2.0 causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
}

/// FMI 2.0 variability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// The type of a variable with its accessors into the model `M`.
pub enum Kind<M> {
    Real {
        start: f64,
        unit: Option<&'static str>,
        min: Option<f64>,
        max: Option<f64>,
        get: fn(&M) -> f64,
        set: fn(&mut M, f64),
    },
    Integer {
        start: i32,
        min: Option<i32>,
        max: Option<i32>,
        get: fn(&M) -> i32,
        set: fn(&mut M, i32),
    },
    Boolean {
        start: bool,
        get: fn(&M) -> bool,
        set: fn(&mut M, bool),
    },
    String {
        start: &'static str,
        get: fn(&M) -> &str,
        set: fn(&mut M, &str),
    },
}

/// The FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
}

impl BaseType {
    pub fn as_str(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

/// An FMI 3.0 array output: a Float64 array (row-major, `dims` its dimensions) that the model
/// computes, e.g. the full 2x2 covariance of an estimate or the four channels of a sensor. FMI
/// 2.0 has no arrays: there the same quantities are the table's scalars (where they exist).
pub struct ArrayVar<M> {
    pub name: &'static str,
    /// one unit for every element (None: the elements' units differ, as a state's covariance)
    pub unit: Option<&'static str>,
    pub description: &'static str,
    pub dims: &'static [usize],
    /// writes the elements, row-major, into a slice of `len()` values
    pub get: fn(&M, &mut [f64]),
}

impl<M> ArrayVar<M> {
    /// The number of elements.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An FMI 3.0 array output (see [`ArrayVar`]).
pub fn real_output_array<M>(
    name: &'static str,
    unit: Option<&'static str>,
    dims: &'static [usize],
    description: &'static str,
    get: fn(&M, &mut [f64]),
) -> ArrayVar<M> {
    ArrayVar { name, unit, description, dims, get }
}

/// One row of the variable table.
pub struct Var<M> {
    pub name: &'static str,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub kind: Kind<M>,
}

impl<M> Var<M> {
    pub fn base_type(&self) -> BaseType {
        match self.kind {
            Kind::Real { .. } => BaseType::Real,
            Kind::Integer { .. } => BaseType::Integer,
            Kind::Boolean { .. } => BaseType::Boolean,
            Kind::String { .. } => BaseType::String,
        }
    }

    /// Outputs are calculated by the model; everything else has a start value.
    pub fn has_start(&self) -> bool {
        self.causality != Causality::Output
    }

    /// Sets the start value (outputs: nothing to set).
    pub fn apply_start(&self, m: &mut M) {
        if !self.has_start() {
            return;
        }
        match &self.kind {
            Kind::Real { start, set, .. } => set(m, *start),
            Kind::Integer { start, set, .. } => set(m, *start),
            Kind::Boolean { start, set, .. } => set(m, *start),
            Kind::String { start, set, .. } => set(m, start),
        }
    }
}

/// Builders that keep variable tables short and readable. The accessors are non-capturing
/// closures, e.g. `real_param("D_n", 19.2e-6, "m", "nominal gap", |m| m.p.d_n, |m, v| m.p.d_n = v)`.
/// (`real` takes every attribute of a Real row: the others are its short forms.)
#[allow(clippy::too_many_arguments)]
pub fn real<M>(
    name: &'static str,
    causality: Causality,
    variability: Variability,
    start: f64,
    unit: Option<&'static str>,
    description: &'static str,
    get: fn(&M) -> f64,
    set: fn(&mut M, f64),
) -> Var<M> {
    Var { name, description, causality, variability, kind: Kind::Real { start, unit, min: None, max: None, get, set } }
}

/// A Real input (continuous, with a start value).
pub fn real_input<M>(
    name: &'static str,
    start: f64,
    unit: &'static str,
    description: &'static str,
    get: fn(&M) -> f64,
    set: fn(&mut M, f64),
) -> Var<M> {
    real(name, Causality::Input, Variability::Continuous, start, Some(unit), description, get, set)
}

/// A Real output (continuous, calculated).
pub fn real_output<M>(name: &'static str, unit: &'static str, description: &'static str, get: fn(&M) -> f64) -> Var<M> {
    real(name, Causality::Output, Variability::Continuous, 0.0, Some(unit), description, get, |_, _| {})
}

/// A fixed Real parameter.
pub fn real_param<M>(
    name: &'static str,
    start: f64,
    unit: &'static str,
    description: &'static str,
    get: fn(&M) -> f64,
    set: fn(&mut M, f64),
) -> Var<M> {
    real(name, Causality::Parameter, Variability::Fixed, start, Some(unit), description, get, set)
}

/// A fixed Integer parameter with bounds.
pub fn int_param<M>(
    name: &'static str,
    start: i32,
    min: Option<i32>,
    max: Option<i32>,
    description: &'static str,
    get: fn(&M) -> i32,
    set: fn(&mut M, i32),
) -> Var<M> {
    Var {
        name,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Integer { start, min, max, get, set },
    }
}

/// An Integer output (discrete, calculated: a count, an event index).
pub fn int_output<M>(name: &'static str, description: &'static str, get: fn(&M) -> i32) -> Var<M> {
    Var {
        name,
        description,
        causality: Causality::Output,
        variability: Variability::Discrete,
        kind: Kind::Integer { start: 0, min: None, max: None, get, set: |_, _| {} },
    }
}

/// A fixed String parameter.
pub fn string_param<M>(
    name: &'static str,
    start: &'static str,
    description: &'static str,
    get: fn(&M) -> &str,
    set: fn(&mut M, &str),
) -> Var<M> {
    Var {
        name,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::String { start, get, set },
    }
}

/// A Boolean output (discrete, calculated: an event flag).
pub fn bool_output<M>(name: &'static str, description: &'static str, get: fn(&M) -> bool) -> Var<M> {
    Var {
        name,
        description,
        causality: Causality::Output,
        variability: Variability::Discrete,
        kind: Kind::Boolean { start: false, get, set: |_, _| {} },
    }
}

/// A fixed Boolean parameter.
pub fn bool_param<M>(
    name: &'static str,
    start: bool,
    description: &'static str,
    get: fn(&M) -> bool,
    set: fn(&mut M, bool),
) -> Var<M> {
    Var {
        name,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Boolean { start, get, set },
    }
}

/// A Boolean variable.
pub fn boolean<M>(
    name: &'static str,
    causality: Causality,
    variability: Variability,
    start: bool,
    description: &'static str,
    get: fn(&M) -> bool,
    set: fn(&mut M, bool),
) -> Var<M> {
    Var { name, description, causality, variability, kind: Kind::Boolean { start, get, set } }
}

impl<M> Var<M> {
    /// Bounds for a Real (checked on every set, written to the model description).
    pub fn bounds(mut self, lo: Option<f64>, hi: Option<f64>) -> Self {
        if let Kind::Real { min, max, .. } = &mut self.kind {
            *min = lo;
            *max = hi;
        }
        self
    }
    /// Make a parameter tunable (settable between steps).
    pub fn tunable(mut self) -> Self {
        self.variability = Variability::Tunable;
        self
    }
}

/// Value-reference maps of a table: for each base type, the table indices in order.
#[derive(Clone, Debug, Default)]
pub struct VrMap {
    pub real: Vec<usize>,
    pub integer: Vec<usize>,
    pub boolean: Vec<usize>,
    pub string: Vec<usize>,
}

impl VrMap {
    pub fn new<M>(vars: &[Var<M>]) -> Self {
        let mut m = VrMap::default();
        for (i, v) in vars.iter().enumerate() {
            match v.base_type() {
                BaseType::Real => m.real.push(i),
                BaseType::Integer => m.integer.push(i),
                BaseType::Boolean => m.boolean.push(i),
                BaseType::String => m.string.push(i),
            }
        }
        m
    }

    pub fn of(&self, t: BaseType) -> &[usize] {
        match t {
            BaseType::Real => &self.real,
            BaseType::Integer => &self.integer,
            BaseType::Boolean => &self.boolean,
            BaseType::String => &self.string,
        }
    }

    /// Value reference of table entry `i`.
    pub fn vr_of(&self, t: BaseType, i: usize) -> u32 {
        self.of(t).iter().position(|&j| j == i).map(|p| p as u32).unwrap_or(u32::MAX)
    }
}

/// Checks a table for the mistakes a generator can catch: duplicate names, a start value
/// outside its bounds, an output that is settable by mistake is harmless and not checked.
pub fn check_table<M>(vars: &[Var<M>]) -> Result<(), String> {
    let mut names = std::collections::HashSet::new();
    for v in vars {
        if !names.insert(v.name) {
            return Err(format!("duplicate variable name {}", v.name));
        }
        if let Kind::Real { start, min, max, .. } = v.kind {
            if v.has_start() && (min.is_some_and(|lo| start < lo) || max.is_some_and(|hi| start > hi)) {
                return Err(format!("start value {start} of {} is outside its bounds", v.name));
            }
        }
        if let Kind::Integer { start, min, max, .. } = v.kind {
            if min.is_some_and(|lo| start < lo) || max.is_some_and(|hi| start > hi) {
                return Err(format!("start value {start} of {} is outside its bounds", v.name));
            }
        }
    }
    Ok(())
}

/// The type and value reference of variable `name` of a table (for tools, tests, benches).
pub fn value_reference<M>(vars: &[Var<M>], name: &str) -> Option<(BaseType, u32)> {
    let i = vars.iter().position(|v| v.name == name)?;
    let t = vars[i].base_type();
    Some((t, VrMap::new(vars).vr_of(t, i)))
}
