//! The netlist format (TOML, documented in docs/netlist.md) and its
//! resolution into a flat [`Network`]: instances expanded with their name
//! prefix, references resolved, trees checked for cycles, every element
//! carrying the location it came from.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Loc, NetlistError};
use chip::tree::{JoinOp, StackOut};

// ---- the file as written ---------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    network: Spanned<NetworkSpec>,
    #[serde(default)]
    instance: Vec<Spanned<InstanceSpec>>,
    #[serde(default)]
    population: Vec<Spanned<PopulationSpec>>,
    #[serde(default)]
    source: Vec<Spanned<SourceSpec>>,
    #[serde(default)]
    connection: Vec<Spanned<ConnectionSpec>>,
    #[serde(default)]
    input: Vec<Spanned<PortSpec>>,
    #[serde(default)]
    output: Vec<Spanned<PortSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NetworkSpec {
    name: String,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    dt_ms: Option<f64>,
    #[serde(default)]
    chips: Option<u16>,
    #[serde(default)]
    scale: Option<f64>,
    #[serde(default)]
    snips: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InstanceSpec {
    name: Spanned<String>,
    netlist: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PopulationSpec {
    name: Spanned<String>,
    #[serde(default)]
    size: Option<u32>,
    // Physical units.
    tau_u_ms: Option<f64>,
    tau_v_ms: Option<f64>,
    d_u: Option<f64>,
    d_v: Option<f64>,
    threshold: Option<f64>,
    bias: Option<f64>,
    refractory_ms: Option<f64>,
    // The chip's integer units.
    decay_convention: Option<DecayConvention>,
    decay_u: Option<i64>,
    decay_v: Option<i64>,
    vth_mant: Option<i64>,
    bias_mant: Option<i64>,
    bias_exp: Option<i64>,
    refract_delay: Option<i64>,
    // Trees.
    parent: Option<Spanned<String>>,
    push: Option<Push>,
    join: Option<JoinOp>,
    spiking: Option<bool>,
    saturate: Option<bool>,
}

/// How integer decays in a netlist are to be read (spec §9).
#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum DecayConvention {
    /// The chip's register values 0 … 4095 (the chip adds 1 to decay_u).
    #[default]
    Register,
    /// NxSDK's effective values 0 … 4096: register = value − 1 for u, value for v.
    Nxsdk,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum Push {
    V,
    U,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceSpec {
    name: Spanned<String>,
    #[serde(default)]
    size: Option<u32>,
    /// Steps at which every neuron of the source spikes.
    #[serde(default)]
    times: Vec<u32>,
    /// `[step, index]` pairs.
    #[serde(default)]
    spikes: Vec<[u32; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConnectionSpec {
    from: Spanned<String>,
    to: Spanned<String>,
    weight: Option<f64>,
    weight_mant: Option<i64>,
    weight_exp: Option<i64>,
    #[serde(default)]
    delay: Option<i64>,
    #[serde(default)]
    pattern: Option<Pattern>,
}

/// Which source neurons reach which targets.
#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pattern {
    /// Every source to every target.
    AllToAll,
    /// Source i to target i (equal sizes).
    OneToOne,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PortSpec {
    name: Spanned<String>,
    population: Spanned<String>,
}

// ---- the resolved network ----------------------------------------------------

/// Dynamics in physical units, which the discretizer turns into integers.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatDynamics {
    /// Current decay per step (multiplier), from `d_u` or exp(−dt/τ_u).
    pub d_u: f64,
    /// Voltage decay per step (multiplier).
    pub d_v: f64,
    /// Threshold, in the network's voltage units.
    pub threshold: f64,
    /// Bias added to v each step, in voltage units.
    pub bias: f64,
    /// Steps v is held at 0 after a spike.
    pub refractory_steps: f64,
}

/// Dynamics given in the chip's integer units (passed through unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntDynamics {
    /// decayU register.
    pub decay_u: i64,
    /// decayV register.
    pub decay_v: i64,
    /// vthMant.
    pub vth_mant: i64,
    /// biasMant.
    pub bias_mant: i64,
    /// biasExp.
    pub bias_exp: i64,
    /// refractDelay.
    pub refract_delay: i64,
}

/// A population's dynamics in one of the two unit systems.
#[derive(Debug, Clone, PartialEq)]
pub enum Dynamics {
    /// Physical units.
    Float(FloatDynamics),
    /// Chip units.
    Int(IntDynamics),
}

/// A population of identical compartments.
#[derive(Debug, Clone)]
pub struct Population {
    /// Full name (instance prefixes included).
    pub name: String,
    /// Compartments.
    pub size: u32,
    /// Dynamics.
    pub dynamics: Dynamics,
    /// Index of the parent population in a tree.
    pub parent: Option<usize>,
    /// What it pushes to its parent.
    pub push: StackOut,
    /// How it joins its children's values.
    pub join: JoinOp,
    /// Whether it spikes (false: passes its threshold condition to the parent).
    pub spiking: bool,
    /// Whether a non-spiking compartment holds v at its threshold.
    pub saturate: bool,
    /// Where it was declared.
    pub loc: Loc,
}

/// A spike source with explicit spike times.
#[derive(Debug, Clone)]
pub struct Source {
    /// Full name.
    pub name: String,
    /// Neurons.
    pub size: u32,
    /// (step, neuron) pairs, sorted.
    pub spikes: Vec<(u32, u32)>,
    /// Where it was declared.
    pub loc: Loc,
}

/// Either end of a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    /// A population, by index.
    Population(usize),
    /// A spike source, by index.
    Source(usize),
}

/// The weight of a connection in one of the two unit systems.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Weight {
    /// In voltage units per spike.
    Float(f64),
    /// Mantissa and exponent.
    Int {
        /// wMant.
        mant: i64,
        /// wgtExp.
        exp: i64,
    },
}

/// A set of synapses.
#[derive(Debug, Clone)]
pub struct Connection {
    /// Source.
    pub from: Node,
    /// Target population.
    pub to: usize,
    /// Weight of each synapse.
    pub weight: Weight,
    /// Synaptic delay in steps.
    pub delay: i64,
    /// Which pairs are connected.
    pub pattern: Pattern,
    /// Where it was declared.
    pub loc: Loc,
    /// `connection N` in its file, for messages.
    pub label: String,
}

/// A named port: the compartments of one population.
#[derive(Debug, Clone)]
pub struct Port {
    /// Full name.
    pub name: String,
    /// The population.
    pub population: usize,
    /// Where it was declared.
    pub loc: Loc,
}

/// A netlist with instances expanded and references resolved.
#[derive(Debug, Clone)]
pub struct Network {
    /// The top file's network name.
    pub name: String,
    /// The top file's description.
    pub description: Option<String>,
    /// The file it came from.
    pub file: PathBuf,
    /// Step length in ms (time constants are converted with it).
    pub dt_ms: f64,
    /// Chips on the board to place onto.
    pub chips: u16,
    /// Integer units per voltage unit, if fixed by the netlist.
    pub scale: Option<f64>,
    /// SNIPs by name.
    pub snips: Vec<String>,
    /// Populations.
    pub populations: Vec<Population>,
    /// Spike sources.
    pub sources: Vec<Source>,
    /// Connections.
    pub connections: Vec<Connection>,
    /// Host-written bias ports.
    pub inputs: Vec<Port>,
    /// Host-read spike probes.
    pub outputs: Vec<Port>,
}

impl Network {
    fn empty(file: &Path) -> Self {
        Network {
            name: String::new(),
            description: None,
            file: file.to_path_buf(),
            dt_ms: 1.0,
            chips: 1,
            scale: None,
            snips: Vec::new(),
            populations: Vec::new(),
            sources: Vec::new(),
            connections: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
        }
    }
}

/// Reads and resolves the netlist at `path` (and the netlists it instantiates).
pub fn load(path: &Path) -> Result<Network, NetlistError> {
    let mut net = Network::empty(path);
    Resolver { net: &mut net, names: HashMap::new() }.file(path, "", true, &mut Vec::new())?;
    check_tree_cycles(&net)?;
    Ok(net)
}

/// Parses netlist text as if read from `path`; instances resolve relative to
/// `path`'s directory.
pub fn parse_str(path: &Path, text: &str) -> Result<Network, NetlistError> {
    let mut net = Network::empty(path);
    Resolver { net: &mut net, names: HashMap::new() }.text(path, text, "", true, &mut vec![path.to_path_buf()])?;
    check_tree_cycles(&net)?;
    Ok(net)
}

struct Resolver<'a> {
    net: &'a mut Network,
    /// Full name → node, for reference resolution.
    names: HashMap<String, Node>,
}

impl Resolver<'_> {
    fn file(&mut self, path: &Path, prefix: &str, top: bool, stack: &mut Vec<PathBuf>) -> Result<(), NetlistError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            NetlistError::new(
                &Loc { file: path.to_path_buf(), line: 0, column: 0 },
                "",
                format!("cannot read the netlist: {e}"),
            )
        })?;
        stack.push(path.to_path_buf());
        let r = self.text(path, &text, prefix, top, stack);
        stack.pop();
        r
    }

    fn text(
        &mut self,
        path: &Path,
        text: &str,
        prefix: &str,
        top: bool,
        stack: &mut Vec<PathBuf>,
    ) -> Result<(), NetlistError> {
        let at = |offset: usize| Loc::at(path, text, offset);
        let spec: FileSpec = toml::from_str(text).map_err(|e| {
            let loc = at(e.span().map_or(0, |s| s.start));
            NetlistError::new(&loc, "", e.message().trim().to_string())
        })?;
        let network = spec.network.get_ref();
        if top {
            self.net.name = network.name.clone();
            self.net.description = network.description.clone();
            let loc = at(spec.network.span().start);
            if let Some(dt) = network.dt_ms {
                if !(dt > 0.0 && dt.is_finite()) {
                    return Err(NetlistError::new(
                        &loc,
                        "network",
                        format!("dt_ms must be a positive number, not {dt}"),
                    ));
                }
                self.net.dt_ms = dt;
            }
            if let Some(chips) = network.chips {
                if chips == 0 || chips as usize > chip::spec::MAX_CHIPS {
                    return Err(NetlistError::new(
                        &loc,
                        "network",
                        format!("chips = {chips}; a board has 1 to {}", chip::spec::MAX_CHIPS),
                    ));
                }
                self.net.chips = chips;
            }
            if let Some(scale) = network.scale {
                if !(scale > 0.0 && scale.is_finite()) {
                    return Err(NetlistError::new(
                        &loc,
                        "network",
                        format!("scale must be a positive number, not {scale}"),
                    ));
                }
                self.net.scale = Some(scale);
            }
        }
        for s in &network.snips {
            if !self.net.snips.contains(s) {
                self.net.snips.push(s.clone());
            }
        }
        // Instances first, so this file's connections can reach into them.
        for inst in &spec.instance {
            let i = inst.get_ref();
            let loc = at(inst.span().start);
            check_name(i.name.get_ref(), &at(i.name.span().start), "instance")?;
            let child = path.parent().unwrap_or(Path::new(".")).join(i.netlist.get_ref());
            if stack.iter().any(|p| same_file(p, &child)) {
                return Err(NetlistError::new(
                    &loc,
                    format!("instance '{}'", i.name.get_ref()),
                    format!("{} includes itself", child.display()),
                ));
            }
            if !child.exists() {
                return Err(NetlistError::new(
                    &at(i.netlist.span().start),
                    format!("instance '{}'", i.name.get_ref()),
                    format!("netlist {} does not exist", child.display()),
                ));
            }
            self.file(&child, &format!("{prefix}{}.", i.name.get_ref()), false, stack)?;
        }
        self.populations(&spec, prefix, &at)?;
        self.sources(&spec, prefix, &at)?;
        for (k, c) in spec.connection.iter().enumerate() {
            self.connection(c, k, prefix, &at)?;
        }
        for (kind, ports) in [("input", &spec.input), ("output", &spec.output)] {
            for p in ports {
                let port = self.port(p, kind, prefix, &at)?;
                let list = if kind == "input" { &mut self.net.inputs } else { &mut self.net.outputs };
                if list.iter().any(|q| q.name == port.name) {
                    return Err(NetlistError::new(&port.loc, format!("{kind} '{}'", port.name), "is declared twice"));
                }
                list.push(port);
            }
        }
        Ok(())
    }

    fn declare(&mut self, name: String, node: Node, loc: &Loc, kind: &str) -> Result<(), NetlistError> {
        if self.names.insert(name.clone(), node).is_some() {
            return Err(NetlistError::new(
                loc,
                format!("{kind} '{name}'"),
                "a population or source of this name already exists",
            ));
        }
        Ok(())
    }

    fn populations(&mut self, spec: &FileSpec, prefix: &str, at: &dyn Fn(usize) -> Loc) -> Result<(), NetlistError> {
        let first = self.net.populations.len();
        for p in &spec.population {
            let ps = p.get_ref();
            let loc = at(p.span().start);
            check_name(ps.name.get_ref(), &at(ps.name.span().start), "population")?;
            let name = format!("{prefix}{}", ps.name.get_ref());
            let element = format!("population '{name}'");
            let size = ps.size.unwrap_or(1);
            if size == 0 {
                return Err(NetlistError::new(&loc, element, "size must be at least 1"));
            }
            let dynamics = population_dynamics(ps, self.net.dt_ms, &loc, &element)?;
            let spiking = ps.spiking.unwrap_or(true);
            if ps.saturate == Some(true) && spiking {
                return Err(NetlistError::new(&loc, element, "saturate = true needs spiking = false"));
            }
            if ps.push.is_some() && ps.parent.is_none() {
                return Err(NetlistError::new(&loc, element, "push is set but the population has no parent"));
            }
            let join = ps.join.unwrap_or(JoinOp::Add);
            let push = match ps.push.unwrap_or(Push::V) {
                Push::V => StackOut::Push,
                Push::U => StackOut::PushU,
            };
            let idx = self.net.populations.len();
            self.declare(name.clone(), Node::Population(idx), &loc, "population")?;
            self.net.populations.push(Population {
                name,
                size,
                dynamics,
                parent: None,
                push: if ps.parent.is_some() { push } else { StackOut::Skip },
                join,
                spiking,
                saturate: ps.saturate.unwrap_or(false),
                loc,
            });
        }
        // Parents, once every population of this file is declared.
        for (k, p) in spec.population.iter().enumerate() {
            let Some(parent) = &p.get_ref().parent else { continue };
            let idx = first + k;
            let loc = at(parent.span().start);
            let full = format!("{prefix}{}", parent.get_ref());
            let element = format!("population '{}'", self.net.populations[idx].name);
            let Some(Node::Population(pi)) = self.names.get(&full).copied() else {
                return Err(NetlistError::new(
                    &loc,
                    element,
                    format!("parent '{}' is not a population", parent.get_ref()),
                ));
            };
            if self.net.populations[pi].size != self.net.populations[idx].size {
                return Err(NetlistError::new(
                    &loc,
                    element,
                    format!(
                        "has {} compartments but its parent '{}' has {}; child i joins parent i",
                        self.net.populations[idx].size, self.net.populations[pi].name, self.net.populations[pi].size
                    ),
                ));
            }
            self.net.populations[idx].parent = Some(pi);
        }
        for pi in first..self.net.populations.len() {
            let children = self.net.populations.iter().filter(|c| c.parent == Some(pi)).count();
            if children > 2 {
                let p = &self.net.populations[pi];
                return Err(NetlistError::new(
                    &p.loc,
                    format!("population '{}'", p.name),
                    format!("has {children} child populations; a compartment joins at most 2 (spec §2)"),
                ));
            }
        }
        Ok(())
    }

    fn sources(&mut self, spec: &FileSpec, prefix: &str, at: &dyn Fn(usize) -> Loc) -> Result<(), NetlistError> {
        for s in &spec.source {
            let ss = s.get_ref();
            let loc = at(s.span().start);
            check_name(ss.name.get_ref(), &at(ss.name.span().start), "source")?;
            let name = format!("{prefix}{}", ss.name.get_ref());
            let size = ss.size.unwrap_or(1);
            if size == 0 {
                return Err(NetlistError::new(&loc, format!("source '{name}'"), "size must be at least 1"));
            }
            let mut spikes: Vec<(u32, u32)> = ss.times.iter().flat_map(|&t| (0..size).map(move |i| (t, i))).collect();
            spikes.extend(ss.spikes.iter().map(|&[t, i]| (t, i)));
            for &(t, i) in &spikes {
                if t == 0 {
                    return Err(NetlistError::new(&loc, format!("source '{name}'"), "spike times count steps from 1"));
                }
                if i >= size {
                    return Err(NetlistError::new(
                        &loc,
                        format!("source '{name}'"),
                        format!("spike for neuron {i}, but the source has {size}"),
                    ));
                }
            }
            spikes.sort_unstable();
            spikes.dedup();
            let idx = self.net.sources.len();
            self.declare(name.clone(), Node::Source(idx), &loc, "source")?;
            self.net.sources.push(Source { name, size, spikes, loc });
        }
        Ok(())
    }

    fn connection(
        &mut self,
        c: &Spanned<ConnectionSpec>,
        k: usize,
        prefix: &str,
        at: &dyn Fn(usize) -> Loc,
    ) -> Result<(), NetlistError> {
        let cs = c.get_ref();
        let loc = at(c.span().start);
        let label = format!("connection {} ({} → {})", k + 1, cs.from.get_ref(), cs.to.get_ref());
        let resolve = |r: &Spanned<String>| -> Result<Node, NetlistError> {
            self.names.get(&format!("{prefix}{}", r.get_ref())).copied().ok_or_else(|| {
                NetlistError::new(
                    &at(r.span().start),
                    label.clone(),
                    format!("'{}' is not a population or source", r.get_ref()),
                )
            })
        };
        let from = resolve(&cs.from)?;
        let to = match resolve(&cs.to)? {
            Node::Population(p) => p,
            Node::Source(_) => {
                return Err(NetlistError::new(
                    &at(cs.to.span().start),
                    label,
                    format!("'{}' is a spike source; connections end at populations", cs.to.get_ref()),
                ))
            }
        };
        let weight = match (cs.weight, cs.weight_mant, cs.weight_exp) {
            (Some(w), None, None) => {
                if !w.is_finite() {
                    return Err(NetlistError::new(&loc, label, format!("weight {w} is not a finite number")));
                }
                Weight::Float(w)
            }
            (None, Some(mant), exp) => Weight::Int { mant, exp: exp.unwrap_or(0) },
            (None, None, _) => {
                return Err(NetlistError::new(&loc, label, "needs a weight (physical) or weight_mant (chip units)"))
            }
            _ => {
                return Err(NetlistError::new(
                    &loc,
                    label,
                    "mixes weight (physical) with weight_mant/weight_exp (chip units)",
                ))
            }
        };
        let delay = cs.delay.unwrap_or(0);
        if !(0..=chip::spec::DELAY_MAX as i64).contains(&delay) {
            return Err(NetlistError::new(
                &loc,
                label,
                format!("delay {delay} is outside 0..={} steps", chip::spec::DELAY_MAX),
            ));
        }
        let from_size = match from {
            Node::Population(p) => self.net.populations[p].size,
            Node::Source(s) => self.net.sources[s].size,
        };
        let to_size = self.net.populations[to].size;
        let pattern = cs.pattern.unwrap_or(if from_size == to_size { Pattern::OneToOne } else { Pattern::AllToAll });
        if pattern == Pattern::OneToOne && from_size != to_size {
            return Err(NetlistError::new(
                &loc,
                label,
                format!("one_to_one needs equal sizes ({from_size} → {to_size})"),
            ));
        }
        self.net.connections.push(Connection { from, to, weight, delay, pattern, loc, label });
        Ok(())
    }

    fn port(
        &self,
        p: &Spanned<PortSpec>,
        kind: &str,
        prefix: &str,
        at: &dyn Fn(usize) -> Loc,
    ) -> Result<Port, NetlistError> {
        let ps = p.get_ref();
        let loc = at(p.span().start);
        let name = format!("{prefix}{}", ps.name.get_ref());
        match self.names.get(&format!("{prefix}{}", ps.population.get_ref())) {
            Some(Node::Population(pi)) => {
                let pop = &self.net.populations[*pi];
                if kind == "output" && !pop.spiking {
                    return Err(NetlistError::new(
                        &loc,
                        format!("{kind} '{name}'"),
                        format!("population '{}' does not spike", pop.name),
                    ));
                }
                Ok(Port { name, population: *pi, loc })
            }
            _ => Err(NetlistError::new(
                &at(ps.population.span().start),
                format!("{kind} '{name}'"),
                format!("'{}' is not a population", ps.population.get_ref()),
            )),
        }
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

fn check_name(name: &str, loc: &Loc, kind: &str) -> Result<(), NetlistError> {
    let ok = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !ok {
        return Err(NetlistError::new(
            loc,
            format!("{kind} '{name}'"),
            "names use letters, digits, '_' and '-' only ('.' joins instance prefixes)",
        ));
    }
    Ok(())
}

fn population_dynamics(ps: &PopulationSpec, dt_ms: f64, loc: &Loc, element: &str) -> Result<Dynamics, NetlistError> {
    let physical = [
        ("tau_u_ms", ps.tau_u_ms.is_some()),
        ("tau_v_ms", ps.tau_v_ms.is_some()),
        ("d_u", ps.d_u.is_some()),
        ("d_v", ps.d_v.is_some()),
        ("threshold", ps.threshold.is_some()),
        ("bias", ps.bias.is_some()),
        ("refractory_ms", ps.refractory_ms.is_some()),
    ];
    let hardware = [
        ("decay_u", ps.decay_u.is_some()),
        ("decay_v", ps.decay_v.is_some()),
        ("vth_mant", ps.vth_mant.is_some()),
        ("bias_mant", ps.bias_mant.is_some()),
        ("bias_exp", ps.bias_exp.is_some()),
        ("refract_delay", ps.refract_delay.is_some()),
        ("decay_convention", ps.decay_convention.is_some()),
    ];
    let p = physical.iter().find(|x| x.1).map(|x| x.0);
    let h = hardware.iter().find(|x| x.1).map(|x| x.0);
    let err = |rule: String| NetlistError::new(loc, element, rule);
    if let (Some(p), Some(h)) = (p, h) {
        return Err(err(format!("mixes physical ({p}) and chip-unit ({h}) parameters; use one system per population")));
    }
    if h.is_some() {
        let conv = ps.decay_convention.unwrap_or_default();
        let (du, dv) = (ps.decay_u.unwrap_or(0), ps.decay_v.unwrap_or(0));
        let (decay_u, decay_v) = match conv {
            DecayConvention::Register => (du, dv),
            DecayConvention::Nxsdk => (du - 1, dv),
        };
        return Ok(Dynamics::Int(IntDynamics {
            decay_u,
            decay_v,
            vth_mant: ps.vth_mant.ok_or_else(|| err("chip units need vth_mant".into()))?,
            bias_mant: ps.bias_mant.unwrap_or(0),
            bias_exp: ps.bias_exp.unwrap_or(0),
            refract_delay: ps.refract_delay.unwrap_or(1),
        }));
    }
    let decay = |tau: Option<f64>, d: Option<f64>, tau_name: &str, d_name: &str| -> Result<f64, NetlistError> {
        match (tau, d) {
            (Some(_), Some(_)) => Err(err(format!("give {tau_name} or {d_name}, not both"))),
            (Some(t), None) if t > 0.0 && t.is_finite() => Ok((-dt_ms / t).exp()),
            (Some(t), None) if t == f64::INFINITY => Ok(1.0),
            (Some(t), None) => Err(err(format!("{tau_name} = {t} must be positive"))),
            (None, Some(d)) if (0.0..=1.0).contains(&d) => Ok(d),
            (None, Some(d)) => Err(err(format!("{d_name} = {d} is a per-step factor in 0..=1"))),
            (None, None) => Ok(0.0),
        }
    };
    let refractory_ms = ps.refractory_ms.unwrap_or(0.0);
    if !(refractory_ms >= 0.0 && refractory_ms.is_finite()) {
        return Err(err(format!("refractory_ms = {refractory_ms} must be 0 or more")));
    }
    let threshold = ps.threshold.ok_or_else(|| err("needs a threshold (or vth_mant in chip units)".into()))?;
    let bias = ps.bias.unwrap_or(0.0);
    if !(threshold >= 0.0 && threshold.is_finite() && bias.is_finite()) {
        return Err(err("threshold must be a number ≥ 0 and bias a finite number".into()));
    }
    Ok(Dynamics::Float(FloatDynamics {
        d_u: decay(ps.tau_u_ms, ps.d_u, "tau_u_ms", "d_u")?,
        d_v: decay(ps.tau_v_ms, ps.d_v, "tau_v_ms", "d_v")?,
        threshold,
        bias,
        refractory_steps: refractory_ms / dt_ms,
    }))
}

fn check_tree_cycles(net: &Network) -> Result<(), NetlistError> {
    for (i, p) in net.populations.iter().enumerate() {
        let mut seen = vec![i];
        let mut at = p.parent;
        while let Some(j) = at {
            if seen.contains(&j) {
                let names: Vec<&str> = seen.iter().map(|&k| net.populations[k].name.as_str()).collect();
                return Err(NetlistError::new(
                    &p.loc,
                    format!("population '{}'", p.name),
                    format!("is in a cycle of parents ({} → back)", names.join(" → ")),
                ));
            }
            seen.push(j);
            at = net.populations[j].parent;
        }
    }
    Ok(())
}
