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
use chip::types::{NegVmLimit, PosVmLimit};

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
    #[serde(default)]
    joint: Vec<Spanned<JointSpec>>,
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
    // Per-core registers and placement.
    pos_vm_limit: Option<i64>,
    neg_vm_limit: Option<i64>,
    core: Option<i64>,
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
    /// Explicit synapses: `[pre, post, weight]` or `[pre, post, weight, delay]`.
    synapses: Option<Vec<Spanned<Vec<f64>>>>,
    /// Explicit synapses from a `.npy` or `.npz` file next to the netlist.
    weights: Option<Spanned<String>>,
    /// What to do with explicit physical weights that round to 0.
    small_weights: Option<SmallWeights>,
}

/// What becomes of an explicit physical weight too small for the chip.
#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum SmallWeights {
    /// Refuse the netlist, naming the synapse.
    #[default]
    Error,
    /// Leave the synapse out, counted in the report.
    Drop,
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

/// One joint of an arm: which bias ports encode its error and rate, and
/// which spike probes move it (docs/netlist.md, "Joints").
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointSpec {
    prefix: Option<String>,
    error_pos: Option<String>,
    error_neg: Option<String>,
    rate_pos: Option<String>,
    rate_neg: Option<String>,
    extensor: Option<MotorNames>,
    flexor: Option<MotorNames>,
    extensor_steps: Option<Vec<i64>>,
    flexor_steps: Option<Vec<i64>>,
}

/// A joint's extensor or flexor: one output port, or several whose spikes
/// all move the joint (motor units recruited at different drives).
#[derive(Deserialize)]
#[serde(untagged)]
enum MotorNames {
    One(String),
    Many(Vec<String>),
}

/// The most output ports one side of a joint may name.
pub const MAX_MOTOR_PORTS: usize = 8;
/// The most angle steps one spike of a motor unit may move its joint.
pub const MAX_UNIT_STEPS: u32 = 64;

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
    /// The voltage ceiling of the cores it is placed on.
    pub pos_vm_limit: PosVmLimit,
    /// The voltage floor of the cores it is placed on.
    pub neg_vm_limit: NegVmLimit,
    /// The board core it must be placed on (chip = core / 128), if pinned.
    pub core: Option<usize>,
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

/// The weight of a synapse in one of the two unit systems.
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

/// One synapse of an explicit connection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Synapse {
    /// Source neuron (index in the source population or spike source).
    pub pre: u32,
    /// Target compartment (index in the target population).
    pub post: u32,
    /// Its weight.
    pub weight: Weight,
    /// Its delay in steps.
    pub delay: u8,
}

/// Which source neurons reach which targets, with which weights.
#[derive(Debug, Clone)]
pub enum Wiring {
    /// Source i to target i (equal sizes), all with one weight.
    OneToOne(Weight),
    /// Every source to every target, all with one weight.
    AllToAll(Weight),
    /// Listed synapses, each with its own weight and delay.
    Explicit(Vec<Synapse>),
}

/// A set of synapses.
#[derive(Debug, Clone)]
pub struct Connection {
    /// Source.
    pub from: Node,
    /// Target population.
    pub to: usize,
    /// Which pairs are connected, and their weights.
    pub wiring: Wiring,
    /// Synaptic delay in steps of the pattern wirings (explicit synapses
    /// carry their own).
    pub delay: u8,
    /// Where it was declared.
    pub loc: Loc,
    /// `connection N` in its file, for messages.
    pub label: String,
    /// What becomes of explicit physical weights that round to 0.
    pub small_weights: SmallWeights,
}

impl Connection {
    /// The one weight of a pattern wiring (`None` for explicit synapses).
    pub fn pattern_weight(&self) -> Option<Weight> {
        match self.wiring {
            Wiring::OneToOne(w) | Wiring::AllToAll(w) => Some(w),
            Wiring::Explicit(_) => None,
        }
    }

    /// Sets the one weight of a pattern wiring; explicit synapses are left as they are.
    pub fn set_pattern_weight(&mut self, w: Weight) {
        if let Wiring::OneToOne(x) | Wiring::AllToAll(x) = &mut self.wiring {
            *x = w;
        }
    }
}

/// The ports that carry one joint of an arm (full names, as in the image).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Joint {
    /// Bias port driven by the position error when θ > θ_d.
    pub error_pos: String,
    /// Bias port driven by the position error when θ < θ_d.
    pub error_neg: String,
    /// Bias port driven by the joint's velocity when it increases.
    pub rate_pos: String,
    /// Bias port driven by the joint's velocity when it decreases.
    pub rate_neg: String,
    /// Spike probes whose spikes move the joint up (extensor, E): one, or
    /// several motor units.
    pub extensor: Vec<String>,
    /// Spike probes whose spikes move the joint down (flexor, F).
    pub flexor: Vec<String>,
    /// Angle steps one spike of each extensor unit makes (1 unless given).
    pub extensor_steps: Vec<u32>,
    /// Angle steps one spike of each flexor unit makes.
    pub flexor_steps: Vec<u32>,
    /// Where it was declared.
    pub loc: Loc,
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
    /// The arm's joints, in order, for the host's closed loop (may be empty).
    pub joints: Vec<Joint>,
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
            joints: Vec::new(),
        }
    }
}

/// Where the resolver reads files (netlists and weight files) from.
pub type ReadFile<'a> = &'a dyn Fn(&Path) -> std::io::Result<Vec<u8>>;

/// Reads files from disk, refusing anything but regular files and anything
/// larger than its kind's limit: [`MAX_NETLIST_BYTES`] for netlists (`.toml`),
/// [`MAX_WEIGHTS_BYTES`] for weight files.
pub fn read_disk(path: &Path) -> std::io::Result<Vec<u8>> {
    let (limit, kind) = if path.extension().is_some_and(|e| e == "toml") {
        (MAX_NETLIST_BYTES, "a netlist file; large connectivity belongs in a weights file (.npy/.npz)")
    } else {
        (MAX_WEIGHTS_BYTES, "a weights file")
    };
    chip::files::read_bounded(path, limit, kind)
}

/// Largest netlist file read, in bytes (about 250,000 connection tables).
pub const MAX_NETLIST_BYTES: u64 = 16 << 20;
/// Largest weights file read, in bytes.
pub const MAX_WEIGHTS_BYTES: u64 = 256 << 20;
/// Deepest chain of `[[instance]]` files.
pub const MAX_INSTANCE_DEPTH: usize = 32;
/// Most instances one network expands.
pub const MAX_INSTANCES: usize = 1 << 16;
/// Most compartments a network may declare: 32 full chips (4,194,304, a
/// Nahuku board), which keeps a compile under a gigabyte of memory (about
/// 180 bytes per compartment while it compiles).
pub const MAX_COMPARTMENTS: u64 = 1 << 22;
/// Most synapses a network may declare: about what one chip's synapse
/// memory holds at 8-bit sparse weights, which keeps a compile under a
/// gigabyte of memory.
pub const MAX_SYNAPSES: u64 = 1 << 23;
/// Most spikes one spike source may list.
pub const MAX_SOURCE_SPIKES: u64 = 1 << 24;

/// Reads and resolves the netlist at `path` (and the netlists it instantiates).
pub fn load(path: &Path) -> Result<Network, NetlistError> {
    load_with(path, &read_disk)
}

/// Like [`load`], reading every file through `read`.
pub fn load_with(path: &Path, read: ReadFile) -> Result<Network, NetlistError> {
    let mut net = Network::empty(path);
    Resolver::new(&mut net, read).file(path, "", true, &mut Vec::new())?;
    finish(net)
}

/// Parses netlist text as if read from `path`; instances and weight files
/// resolve relative to `path`'s directory, on disk.
pub fn parse_str(path: &Path, text: &str) -> Result<Network, NetlistError> {
    parse_str_with(path, text, &read_disk)
}

/// Like [`parse_str`], reading the files it names (instances, weight files)
/// through `read`.
pub fn parse_str_with(path: &Path, text: &str, read: ReadFile) -> Result<Network, NetlistError> {
    if text.len() as u64 > MAX_NETLIST_BYTES {
        return Err(NetlistError::new(
            &whole_file(path),
            "",
            format!("{} bytes of netlist text; a netlist is at most {MAX_NETLIST_BYTES}", text.len()),
        ));
    }
    let mut net = Network::empty(path);
    Resolver::new(&mut net, read).text(path, text, "", true, &mut vec![path.to_path_buf()])?;
    finish(net)
}

fn finish(net: Network) -> Result<Network, NetlistError> {
    check_tree_cycles(&net)?;
    check_joints(&net)?;
    Ok(net)
}

/// One netlist file: its text (for locations) and what it says.
struct Parsed {
    text: String,
    spec: FileSpec,
}

impl Parsed {
    fn new(path: &Path, text: String) -> Result<Self, NetlistError> {
        let spec: FileSpec = toml::from_str(&text).map_err(|e| {
            let loc = crate::error::Lines::new(&text).loc(path, e.span().map_or(0, |s| s.start));
            NetlistError::new(&loc, "", e.message().trim().to_string())
        })?;
        Ok(Parsed { text, spec })
    }
}

struct Resolver<'a> {
    net: &'a mut Network,
    read: ReadFile<'a>,
    /// Files read so far, parsed.
    parsed: HashMap<PathBuf, std::rc::Rc<Parsed>>,
    /// Each path's canonical form, found once: the self-inclusion check
    /// compares every instance with the files above it, and a path's
    /// canonical form costs a system call per component.
    canonical: HashMap<PathBuf, PathBuf>,
    /// Instances expanded so far.
    instances: usize,
    /// Full name → node, for reference resolution.
    names: HashMap<String, Node>,
    /// Compartments and synapses declared so far, against the bounds.
    compartments: u64,
    synapses: u64,
}

fn whole_file(path: &Path) -> Loc {
    Loc { file: path.to_path_buf(), line: 1, column: 1 }
}

impl<'a> Resolver<'a> {
    fn new(net: &'a mut Network, read: ReadFile<'a>) -> Self {
        Resolver {
            net,
            read,
            parsed: HashMap::new(),
            canonical: HashMap::new(),
            instances: 0,
            names: HashMap::new(),
            compartments: 0,
            synapses: 0,
        }
    }

    /// `path` resolved through links and `..`, or as given where it names
    /// no file on disk (a reader's own files); the same file gives the same
    /// key either way.
    fn canonical(&mut self, path: &Path) -> PathBuf {
        if let Some(c) = self.canonical.get(path) {
            return c.clone();
        }
        let c = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        self.canonical.insert(path.to_path_buf(), c.clone());
        c
    }

    fn file(&mut self, path: &Path, prefix: &str, top: bool, stack: &mut Vec<PathBuf>) -> Result<(), NetlistError> {
        let bytes = (self.read)(path).map_err(|e| {
            NetlistError::new(
                &Loc { file: path.to_path_buf(), line: 0, column: 0 },
                "",
                format!("cannot read the netlist: {e}"),
            )
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            NetlistError::new(
                &whole_file(path),
                "",
                format!("is not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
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
        let parsed = Parsed::new(path, text.to_string())?;
        self.resolve(path, &parsed, prefix, top, stack)
    }

    /// Adds the contents of one parsed file, its names prefixed by `prefix`.
    fn resolve(
        &mut self,
        path: &Path,
        parsed: &Parsed,
        prefix: &str,
        top: bool,
        stack: &mut Vec<PathBuf>,
    ) -> Result<(), NetlistError> {
        let lines = crate::error::Lines::new(&parsed.text);
        let at = |offset: usize| lines.loc(path, offset);
        let spec = &parsed.spec;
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
        let joints_before = self.net.joints.len();
        for inst in &spec.instance {
            let i = inst.get_ref();
            let loc = at(inst.span().start);
            let element = format!("instance '{}'", i.name.get_ref());
            check_name(i.name.get_ref(), &at(i.name.span().start), "instance")?;
            let child = path.parent().unwrap_or(Path::new(".")).join(i.netlist.get_ref());
            let key = self.canonical(&child);
            if stack.iter().any(|p| self.canonical(p) == key) {
                return Err(NetlistError::new(&loc, element, format!("{} includes itself", child.display())));
            }
            if stack.len() >= MAX_INSTANCE_DEPTH {
                return Err(NetlistError::new(
                    &loc,
                    element,
                    format!("instances nest deeper than {MAX_INSTANCE_DEPTH} files"),
                ));
            }
            self.instances += 1;
            if self.instances > MAX_INSTANCES {
                return Err(NetlistError::new(
                    &loc,
                    element,
                    format!("the network has more than {MAX_INSTANCES} instances"),
                ));
            }
            // Each file is read and parsed once, however often it is instantiated.
            let child_parsed = match self.parsed.get(&child) {
                Some(p) => p.clone(),
                None => {
                    let nloc = at(i.netlist.span().start);
                    let bytes = (self.read)(&child).map_err(|e| {
                        NetlistError::new(&nloc, element.clone(), format!("cannot read {}: {e}", child.display()))
                    })?;
                    let text = String::from_utf8(bytes).map_err(|_| {
                        NetlistError::new(&nloc, element.clone(), format!("{} is not UTF-8 text", child.display()))
                    })?;
                    let p = std::rc::Rc::new(Parsed::new(&child, text)?);
                    self.parsed.insert(child.clone(), p.clone());
                    p
                }
            };
            stack.push(child.clone());
            let r = self.resolve(&child, &child_parsed, &format!("{prefix}{}.", i.name.get_ref()), false, stack);
            stack.pop();
            r?;
        }
        self.populations(spec, prefix, &at)?;
        self.sources(spec, prefix, &at)?;
        for (k, c) in spec.connection.iter().enumerate() {
            self.connection(c, k, prefix, path, &at)?;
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
        // A file's own joints replace those of its instances.
        if !spec.joint.is_empty() {
            self.net.joints.truncate(joints_before);
            for (k, j) in spec.joint.iter().enumerate() {
                let joint = joint(j.get_ref(), prefix, &at(j.span().start), k)?;
                self.net.joints.push(joint);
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
            self.compartments += u64::from(size);
            if self.compartments > MAX_COMPARTMENTS {
                return Err(NetlistError::new(
                    &loc,
                    element,
                    format!(
                        "size {size} brings the network to {} compartments; a netlist holds at most {MAX_COMPARTMENTS}",
                        self.compartments
                    ),
                ));
            }
            let dynamics = population_dynamics(ps, self.net.dt_ms, &loc, &element)?;
            let register = |v: Option<i64>, default: u8, max: u8, key: &str| -> Result<u8, NetlistError> {
                match v {
                    None => Ok(default),
                    Some(x) if (0..=i64::from(max)).contains(&x) => Ok(x as u8),
                    Some(x) => {
                        Err(NetlistError::new(&loc, element.clone(), format!("{key} = {x} is outside 0..={max}")))
                    }
                }
            };
            let pos =
                register(ps.pos_vm_limit, chip::spec::POS_VM_LIMIT_MAX, chip::spec::POS_VM_LIMIT_MAX, "pos_vm_limit")?;
            let neg =
                register(ps.neg_vm_limit, chip::spec::NEG_VM_LIMIT_MAX, chip::spec::NEG_VM_LIMIT_MAX, "neg_vm_limit")?;
            let board = i64::from(self.net.chips) * chip::spec::CORES_PER_CHIP as i64;
            let core = match ps.core {
                None => None,
                Some(c) if (0..board).contains(&c) => Some(c as usize),
                Some(c) => {
                    return Err(NetlistError::new(
                        &loc,
                        element,
                        format!(
                            "core = {c} is not on the board: {} chip(s) have cores 0..={}",
                            self.net.chips,
                            board - 1
                        ),
                    ))
                }
            };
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
                pos_vm_limit: PosVmLimit::new(pos).expect("checked above"),
                neg_vm_limit: NegVmLimit::new(neg).expect("checked above"),
                core,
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
        let mut child_count = vec![0usize; self.net.populations.len() - first];
        for c in &self.net.populations[first..] {
            if let Some(pi) = c.parent {
                child_count[pi - first] += 1; // parents are in the same file
            }
        }
        for pi in first..self.net.populations.len() {
            let children = child_count[pi - first];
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
            let count = u64::from(size) * ss.times.len() as u64 + ss.spikes.len() as u64;
            if count > MAX_SOURCE_SPIKES {
                return Err(NetlistError::new(
                    &loc,
                    format!("source '{name}'"),
                    format!(
                        "{count} spikes ({size} neurons × {} times); a source holds at most {MAX_SOURCE_SPIKES}",
                        ss.times.len()
                    ),
                ));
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
        path: &Path,
        at: &dyn Fn(usize) -> Loc,
    ) -> Result<(), NetlistError> {
        let cs = c.get_ref();
        let loc = at(c.span().start);
        let label = format!("connection {} ({} → {})", k + 1, cs.from.get_ref(), cs.to.get_ref());
        let err = |rule: String| NetlistError::new(&loc, label.clone(), rule);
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
        let delay = cs.delay.unwrap_or(0);
        if !(0..=chip::spec::DELAY_MAX as i64).contains(&delay) {
            return Err(err(format!("delay {delay} is outside 0..={} steps", chip::spec::DELAY_MAX)));
        }
        let delay = delay as u8;
        let from_size = match from {
            Node::Population(p) => self.net.populations[p].size,
            Node::Source(s) => self.net.sources[s].size,
        };
        let to_size = self.net.populations[to].size;
        let explicit = cs.synapses.is_some() || cs.weights.is_some();
        let wiring = if explicit {
            if cs.synapses.is_some() && cs.weights.is_some() {
                return Err(err("give synapses (inline) or weights (a file), not both".into()));
            }
            if cs.pattern.is_some() || cs.weight.is_some() || cs.weight_mant.is_some() {
                return Err(err(
                    "explicit synapses carry their own weights: pattern, weight and weight_mant do not apply \
                     (weight_exp = E reads the weights as mantissas)"
                        .into(),
                ));
            }
            let units = match cs.weight_exp {
                None => Units::Physical,
                Some(e) if (chip::spec::WEIGHT_EXP_MIN as i64..=chip::spec::WEIGHT_EXP_MAX as i64).contains(&e) => {
                    Units::Mantissa(e)
                }
                Some(e) => {
                    return Err(err(format!(
                        "weight_exp = {e} is outside {}..={}",
                        chip::spec::WEIGHT_EXP_MIN,
                        chip::spec::WEIGHT_EXP_MAX
                    )))
                }
            };
            let shape = Shape { pre: from_size, post: to_size, delay, units };
            let synapses = match (&cs.synapses, &cs.weights) {
                (Some(list), _) => inline_synapses(list, &shape, &label, at)?,
                (_, Some(file)) => {
                    let file_path = path.parent().unwrap_or(Path::new(".")).join(file.get_ref());
                    let floc = at(file.span().start);
                    crate::weights::read(&file_path, self.read, &shape)
                        .map_err(|rule| NetlistError::new(&floc, label.clone(), rule))?
                }
                (None, None) => unreachable!("explicit means one of the two"),
            };
            Wiring::Explicit(synapses)
        } else {
            let weight = match (cs.weight, cs.weight_mant, cs.weight_exp) {
                (Some(w), None, None) => {
                    if !w.is_finite() {
                        return Err(err(format!("weight {w} is not a finite number")));
                    }
                    Weight::Float(w)
                }
                (None, Some(mant), exp) => Weight::Int { mant, exp: exp.unwrap_or(0) },
                (None, None, _) => {
                    return Err(err("needs a weight (physical), weight_mant (chip units), synapses or weights".into()))
                }
                _ => return Err(err("mixes weight (physical) with weight_mant/weight_exp (chip units)".into())),
            };
            let pattern =
                cs.pattern.unwrap_or(if from_size == to_size { Pattern::OneToOne } else { Pattern::AllToAll });
            match pattern {
                Pattern::OneToOne if from_size != to_size => {
                    return Err(err(format!("one_to_one needs equal sizes ({from_size} → {to_size})")));
                }
                Pattern::OneToOne => Wiring::OneToOne(weight),
                Pattern::AllToAll => Wiring::AllToAll(weight),
            }
        };
        let count = match &wiring {
            Wiring::OneToOne(_) => u64::from(from_size),
            Wiring::AllToAll(_) => u64::from(from_size) * u64::from(to_size),
            Wiring::Explicit(list) => list.len() as u64,
        };
        self.synapses += count;
        if self.synapses > MAX_SYNAPSES {
            return Err(err(format!(
                "{count} synapses bring the network to {}; a netlist holds at most {MAX_SYNAPSES}",
                self.synapses
            )));
        }
        let small_weights = cs.small_weights.unwrap_or_default();
        if small_weights == SmallWeights::Drop && !(explicit && cs.weight_exp.is_none()) {
            return Err(err("small_weights = \"drop\" applies to explicit synapses with physical weights".into()));
        }
        self.net.connections.push(Connection { from, to, wiring, delay, loc, label, small_weights });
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

/// How explicit weights are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// Voltage units per spike (discretized like `weight`).
    Physical,
    /// Integer mantissas at this weight exponent (chip units).
    Mantissa(i64),
}

/// What explicit synapses are checked against.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// Source neurons.
    pub pre: u32,
    /// Target compartments.
    pub post: u32,
    /// Delay of synapses that give none.
    pub delay: u8,
    /// How the weights are written.
    pub units: Units,
}

impl Shape {
    /// Checks one synapse and turns it into a [`Synapse`]; `what` names it.
    pub fn synapse(&self, pre: f64, post: f64, weight: f64, delay: Option<f64>) -> Result<Synapse, String> {
        let index = |x: f64, n: u32, side: &str| -> Result<u32, String> {
            if x.fract() == 0.0 && x >= 0.0 && x < f64::from(n) {
                Ok(x as u32)
            } else {
                Err(format!("{side} index {x} is not a neuron of the {n} on that side"))
            }
        };
        let pre = index(pre, self.pre, "pre")?;
        let post = index(post, self.post, "post")?;
        if !weight.is_finite() {
            return Err(format!("weight {weight} is not a finite number"));
        }
        let weight = match self.units {
            Units::Physical => Weight::Float(weight),
            Units::Mantissa(exp) => {
                if weight.fract() != 0.0 || !(-256.0..=255.0).contains(&weight) {
                    return Err(format!("weight mantissa {weight} is not an integer in −256..=255"));
                }
                Weight::Int { mant: weight as i64, exp }
            }
        };
        let delay = match delay {
            None => self.delay,
            Some(d) if d.fract() == 0.0 && (0.0..=f64::from(chip::spec::DELAY_MAX)).contains(&d) => d as u8,
            Some(d) => {
                return Err(format!("delay {d} is not a whole number of steps in 0..={}", chip::spec::DELAY_MAX))
            }
        };
        Ok(Synapse { pre, post, weight, delay })
    }
}

fn inline_synapses(
    list: &[Spanned<Vec<f64>>],
    shape: &Shape,
    label: &str,
    at: &dyn Fn(usize) -> Loc,
) -> Result<Vec<Synapse>, NetlistError> {
    if list.len() as u64 > MAX_SYNAPSES {
        return Err(NetlistError::new(&at(0), label, format!("more than {MAX_SYNAPSES} synapses")));
    }
    list.iter()
        .enumerate()
        .map(|(k, entry)| {
            let e = entry.get_ref();
            let r = match e[..] {
                [pre, post, w] => shape.synapse(pre, post, w, None),
                [pre, post, w, d] => shape.synapse(pre, post, w, Some(d)),
                _ => Err(format!(
                    "has {} numbers; a synapse is [pre, post, weight] or [pre, post, weight, delay]",
                    e.len()
                )),
            };
            r.map_err(|rule| NetlistError::new(&at(entry.span().start), format!("{label}, synapse {}", k + 1), rule))
        })
        .collect()
}

fn joint(j: &JointSpec, prefix: &str, loc: &Loc, k: usize) -> Result<Joint, NetlistError> {
    let element = format!("joint {}", k + 1);
    let motor = |m: &Option<MotorNames>, key: &str| -> Result<Option<Vec<String>>, NetlistError> {
        let names = match m {
            None => return Ok(None),
            Some(MotorNames::One(n)) => vec![n.clone()],
            Some(MotorNames::Many(v)) => v.clone(),
        };
        if names.is_empty() || names.len() > MAX_MOTOR_PORTS {
            let rule = format!("{key} names 1 to {MAX_MOTOR_PORTS} output ports, not {}", names.len());
            return Err(NetlistError::new(loc, element.clone(), rule));
        }
        Ok(Some(names.iter().map(|n| format!("{prefix}{n}")).collect()))
    };
    let (extensor, flexor) = (motor(&j.extensor, "extensor")?, motor(&j.flexor, "flexor")?);
    let named = [&j.error_pos, &j.error_neg, &j.rate_pos, &j.rate_neg];
    let given =
        named.iter().filter(|n| n.is_some()).count() + usize::from(extensor.is_some()) + usize::from(flexor.is_some());
    let (names, extensor, flexor): (Vec<String>, Vec<String>, Vec<String>) = match (&j.prefix, given) {
        (Some(p), 0) => (
            ["eppc_pos", "eppc_neg", "dppc_pos", "dppc_neg"].iter().map(|d| format!("{prefix}{p}{d}")).collect(),
            vec![format!("{prefix}{p}e")],
            vec![format!("{prefix}{p}f")],
        ),
        (None, 6) => (
            named.iter().map(|n| format!("{prefix}{}", n.as_deref().unwrap_or_default())).collect(),
            extensor.unwrap_or_default(),
            flexor.unwrap_or_default(),
        ),
        (Some(_), _) => {
            return Err(NetlistError::new(loc, element, "give prefix or the six port names, not both"));
        }
        (None, _) => {
            return Err(NetlistError::new(
                loc,
                element,
                "needs prefix, or all of error_pos, error_neg, rate_pos, rate_neg, extensor and flexor",
            ))
        }
    };
    let steps = |given: &Option<Vec<i64>>, units: &[String], key: &str| -> Result<Vec<u32>, NetlistError> {
        let Some(given) = given else { return Ok(vec![1; units.len()]) };
        if given.len() != units.len() {
            let rule = format!("{key}_steps gives {} numbers for {} {key} ports", given.len(), units.len());
            return Err(NetlistError::new(loc, element.clone(), rule));
        }
        given
            .iter()
            .map(|&n| match u32::try_from(n) {
                Ok(n) if (1..=MAX_UNIT_STEPS).contains(&n) => Ok(n),
                _ => Err(NetlistError::new(
                    loc,
                    element.clone(),
                    format!("{key}_steps = {n}: a unit's spike moves 1 to {MAX_UNIT_STEPS} angle steps"),
                )),
            })
            .collect()
    };
    let extensor_steps = steps(&j.extensor_steps, &extensor, "extensor")?;
    let flexor_steps = steps(&j.flexor_steps, &flexor, "flexor")?;
    let [error_pos, error_neg, rate_pos, rate_neg]: [String; 4] = names.try_into().expect("four names");
    Ok(Joint {
        error_pos,
        error_neg,
        rate_pos,
        rate_neg,
        extensor,
        flexor,
        extensor_steps,
        flexor_steps,
        loc: loc.clone(),
    })
}

/// Every joint's ports are ports of the network: inputs for the four
/// encodings, outputs for E and F (`name` or `name[i]` of a larger port).
fn check_joints(net: &Network) -> Result<(), NetlistError> {
    let has = |ports: &[Port], name: &str| {
        ports.iter().any(|p| {
            let size = net.populations[p.population].size;
            if size == 1 {
                p.name == name
            } else {
                name.strip_prefix(p.name.as_str())
                    .and_then(|r| r.strip_prefix('['))
                    .and_then(|r| r.strip_suffix(']'))
                    .and_then(|i| i.parse::<u32>().ok())
                    .is_some_and(|i| i < size)
            }
        })
    };
    for (k, j) in net.joints.iter().enumerate() {
        let element = format!("joint {}", k + 1);
        for (key, name) in [
            ("error_pos", &j.error_pos),
            ("error_neg", &j.error_neg),
            ("rate_pos", &j.rate_pos),
            ("rate_neg", &j.rate_neg),
        ] {
            if !has(&net.inputs, name) {
                return Err(NetlistError::new(&j.loc, element, format!("{key} '{name}' is not an [[input]] port")));
            }
        }
        let motors = j.extensor.iter().map(|n| ("extensor", n)).chain(j.flexor.iter().map(|n| ("flexor", n)));
        for (key, name) in motors {
            if !has(&net.outputs, name) {
                return Err(NetlistError::new(&j.loc, element, format!("{key} '{name}' is not an [[output]] port")));
            }
        }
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
        // Each key's range in the convention it is written in, and the register it becomes.
        let max = i64::from(chip::spec::DECAY_MAX);
        let register = |key: &str, value: Option<i64>, lo: i64, hi: i64, offset: i64, why: &str| match value {
            None => Ok(0),
            Some(x) if (lo..=hi).contains(&x) => Ok(x - offset),
            Some(x) => Err(err(format!("{key} = {x} is outside {lo}..={hi} ({why})"))),
        };
        let (decay_u, decay_v) = match conv {
            DecayConvention::Register => (
                register("decay_u", ps.decay_u, 0, max, 0, "a 12-bit register")?,
                register("decay_v", ps.decay_v, 0, max, 0, "a 12-bit register")?,
            ),
            DecayConvention::Nxsdk => (
                register(
                    "decay_u",
                    ps.decay_u,
                    1,
                    max + 1,
                    1,
                    "NxSDK's current decay: the chip adds 1 to the register, so u always decays by at least 1/4096",
                )?,
                register(
                    "decay_v",
                    ps.decay_v,
                    0,
                    max,
                    0,
                    "NxSDK's voltage decay is the 12-bit register itself; 4095 is the strongest",
                )?,
            ),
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
    // Walk up from each population, marking the walk; a walk that meets
    // itself is a cycle, one that meets a finished walk is not. Linear.
    const NEW: u8 = 0;
    const ON_WALK: u8 = 1;
    const DONE: u8 = 2;
    let mut state = vec![NEW; net.populations.len()];
    for i in 0..net.populations.len() {
        let mut walk: Vec<usize> = Vec::new();
        let mut at = Some(i);
        while let Some(j) = at {
            match state[j] {
                DONE => break,
                ON_WALK => {
                    let p = &net.populations[j];
                    let start = walk.iter().position(|&k| k == j).unwrap_or(0);
                    let names: Vec<&str> = walk[start..].iter().map(|&k| net.populations[k].name.as_str()).collect();
                    return Err(NetlistError::new(
                        &p.loc,
                        format!("population '{}'", p.name),
                        format!("is in a cycle of parents ({} → back)", names.join(" → ")),
                    ));
                }
                _ => {
                    state[j] = ON_WALK;
                    walk.push(j);
                    at = net.populations[j].parent;
                }
            }
        }
        for k in walk {
            state[k] = DONE;
        }
    }
    Ok(())
}
