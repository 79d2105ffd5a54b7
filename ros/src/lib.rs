//! # corti_ros
//!
//! The ROS 2 edge: Corti's three nodes on `ros2-client` (pure Rust, RustDDS), the
//! `--ros-args` conventions and ROS parameter files.
//!
//! - [`args`]: `--ros-args` blocks, name resolution and remapping.
//! - [`params`]: parameter files in the ROS layout and `-p` overrides, into typed structs.
//! - [`cochlea`], [`stimulus`], [`readout`]: the nodes, each an async task on tokio.
//! - [`launch`]: all three in one process (per ear), with a demo sequence.

/// Tells the operator: `line` on stderr as `<who>: <line>`, and on `/rosout` at `level`
/// (`Info`, `Warn`, ...), from `node`.
macro_rules! say {
    ($node:expr, $level:ident, $who:expr, $($arg:tt)*) => {{
        let line = format!($($arg)*);
        eprintln!("{}: {line}", $who);
        ros2_client::rosout!($node, ros2_client::ros2::LogLevel::$level, "{line}");
    }};
}

pub mod args;
pub mod cochlea;
pub mod frames;
pub mod launch;
pub mod params;
pub mod readout;
pub mod record;
pub mod security;
pub mod stimulus;

use anyhow::{anyhow, Context as _, Result};
use ros2_client::{Context, ContextOptions, Name, Node, NodeName, NodeOptions, QosProfile};

use self::args::RosArgs;
use self::params::ParamMap;
use corti_wire::topics::Topic;

/// `ROS_DOMAIN_ID` (0 to 232; default 0).
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => {
            let id: u16 =
                v.trim().parse().map_err(|_| anyhow!("ROS_DOMAIN_ID = {v:?} is not an integer in 0..=232"))?;
            if id > 232 {
                return Err(anyhow!("ROS_DOMAIN_ID = {id} is out of range: it must be in 0..=232"));
            }
            Ok(id)
        }
        _ => Ok(0),
    }
}

/// A DDS participant on `ROS_DOMAIN_ID`, with DDS-Security when the environment asks for it
/// (`ROS_SECURITY_ENABLE`, see [`security`]) in the enclave `ROS_SECURITY_ENCLAVE_OVERRIDE`
/// or `/`.
pub fn context() -> Result<Context> {
    context_for(None)
}

/// [`context`] with the enclave of `--ros-args --enclave` (the override still wins).
pub fn context_for(enclave: Option<&str>) -> Result<Context> {
    let mut options = ContextOptions::new().domain_id(domain_id()?);
    match security::plan(|k| std::env::var(k).ok(), enclave).context("DDS-Security")? {
        security::Plan::Off => {}
        security::Plan::Unsecured(why) => eprintln!("DDS-Security: {why}"),
        security::Plan::Secure { enclave, dir } => {
            eprintln!("DDS-Security: enclave {enclave} ({})", dir.display());
            // SROS2's keys are not encrypted: no password.
            options = options.enable_security(&dir, String::new());
        }
    }
    Context::with_options(options).map_err(|e| anyhow!("creating the DDS participant: {e:?}"))
}

/// Who a node is: its name, namespace, remapping rules and merged parameters.
#[derive(Debug, Clone)]
pub struct Identity {
    /// Node name.
    pub name: String,
    /// Absolute namespace (`/` or `/left`).
    pub namespace: String,
    /// Remapping rules.
    pub remaps: Vec<args::Remap>,
    /// Merged parameters.
    pub params: ParamMap,
}

impl Identity {
    /// From `--ros-args`, with `default_name` unless `__node` renames it and `default_ns`
    /// unless `__ns` moves it.
    pub fn new(ros: &RosArgs, default_name: &str, default_ns: &str) -> Result<Self> {
        let name = ros.node_name.clone().unwrap_or_else(|| default_name.to_string());
        let namespace = match &ros.namespace {
            Some(ns) => ns.clone(),
            None => args::normalise_namespace(default_ns)?,
        };
        // The built-in defaults (by the node's default name), then the user's files and -p.
        let mut params = ParamMap::new();
        params::load_text(params::DEFAULTS, "params/corti.yaml (built in)", default_name, &namespace, &mut params)?;
        params.extend(params::collect(ros, &name, &namespace)?);
        Ok(Self { name, namespace, remaps: ros.remaps.clone(), params })
    }

    /// The resolved (and remapped) absolute name of a relative topic or service.
    pub fn resolve(&self, relative: &str) -> Result<Name> {
        let fq = args::resolve(relative, &self.namespace, &self.name, &self.remaps);
        Name::parse(&fq).map_err(|e| anyhow!("topic name {fq}: {e:?}"))
    }

    /// Creates the node (with `/rosout`) in `ctx`.
    pub fn node(&self, ctx: &Context) -> Result<Node> {
        let nn = NodeName::new(&self.namespace, &self.name).map_err(|e| anyhow!("node name {}: {e:?}", self.name))?;
        ctx.new_node(nn, NodeOptions::new().enable_rosout(true))
            .map_err(|e| anyhow!("creating node {}: {e:?}", self.name))
    }
}

/// The ros2-client profile of a [`corti_wire::qos::Qos`].
pub fn qos(q: corti_wire::qos::Qos) -> QosProfile {
    use corti_wire::qos::{Durability as D, History as H, Reliability as R};
    use ros2_client::qos as policy;
    let p = QosProfile::publisher_default();
    let p = match q.reliability {
        R::Reliable => p.reliability_reliable(ros2_client::qos::WhenFull::DEFAULT),
        R::BestEffort => p.reliability_best_effort(),
    };
    let p = p.durability(match q.durability {
        D::Volatile => policy::Durability::Volatile,
        D::TransientLocal => policy::Durability::TransientLocal,
    });
    p.history(match q.history {
        H::KeepLast(n) => policy::History::KeepLast { depth: n as usize },
        H::KeepAll => policy::History::KeepAll,
    })
}

/// Creates a topic of wire type `T` for `relative` under `id`.
pub fn topic<T: corti_wire::names::RosType>(
    node: &Node,
    id: &Identity,
    relative: &str,
    q: corti_wire::qos::Qos,
) -> Result<ros2_client::dds::rustdds::Topic> {
    let name = id.resolve(relative)?;
    node.create_topic(&name, ros2_client::MessageTypeName::new(T::PACKAGE, T::NAME), &qos(q))
        .map_err(|e| anyhow!("topic {name}: {e:?}"))
        .context("creating a topic")
}

/// The body of the node binaries: `--ros-args` from the command line, the parameters of node
/// `P` checked before the first DDS packet, then the node until Ctrl-C (then the node and its
/// participant are dropped, so peers see it leave). Generic, so that each binary links only
/// its own node (the cochlea and the readout carry no bag readers, hence no SQLite).
pub fn main_of<P: NodeMain>() -> Result<()> {
    let (own, ros) = args::parse(std::env::args().skip(1))?;
    if let Some(a) = own.first() {
        anyhow::bail!("unexpected argument `{a}` (node options go after --ros-args, e.g. -p name:=value)");
    }
    let id = Identity::new(&ros, P::DEFAULT_NAME, "/")?;
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    // Everything from outside is checked before the first DDS packet.
    let p: P = params::typed(&id.name, &id.params)?;
    p.check()?;
    p.prepare()?;
    domain_id()?;
    rt.block_on(async move {
        let mut ctrl_c = std::pin::pin!(tokio::signal::ctrl_c());
        loop {
            let ctx = context_for(ros.enclave.as_deref())?;
            let (tx, rx) = tokio::sync::watch::channel(false);
            let node = id.node_with_params::<P>(&ctx)?;
            let mut task = tokio::spawn(P::run(node, id.clone(), p.clone(), rx));
            let mut tick = tokio::time::interval(WATCHDOG_PERIOD);
            let mut last = std::time::Instant::now();
            let stalled = loop {
                tokio::select! {
                    r = &mut task => return r.map_err(|e| anyhow!("node task: {e}"))?,
                    _ = &mut ctrl_c => break None,
                    _ = tick.tick() => {
                        let now = std::time::Instant::now();
                        let late = now.duration_since(last);
                        last = now;
                        if late > STALL {
                            if !participant_alive(&ctx).await {
                                break Some(late);
                            }
                            eprintln!(
                                "{}: this process did not run for {:.1} s; its DDS participant still runs",
                                id.name,
                                late.as_secs_f64()
                            );
                        }
                    }
                }
            };
            let _ = tx.send(true);
            let Some(late) = stalled else {
                tokio::time::sleep(std::time::Duration::from_millis(200)).await;
                drop(ctx);
                return Ok(());
            };
            eprintln!(
                "{}: this process did not run for {:.1} s (a stall: SIGSTOP, a suspended VM) and its DDS \
                 participant did not survive it; starting the node again on a new one",
                id.name,
                late.as_secs_f64()
            );
            // The node's own resources (the cochlea's model thread and iceoryx2 service) go first.
            match tokio::time::timeout(std::time::Duration::from_secs(10), task).await {
                Ok(r) => r.map_err(|e| anyhow!("node task: {e}"))??,
                Err(_) => anyhow::bail!("the node did not stop within 10 s after a stall"),
            }
            drop(ctx);
        }
    })
}

/// Whether the participant's threads still run. Discovery takes commands through a channel
/// (`assert_liveliness`), and a data writer can only be created through the event loop's: a
/// writer on a probe topic (not a ROS topic: no `rt/` prefix) is made and dropped at once.
/// Either thread may have ended alone, depending on where the stop caught it.
///
/// The probe runs on a thread of its own and is given [`PROBE_DEADLINE`]: when the event loop
/// has ended, RustDDS 0.15 can deadlock inside `create_datawriter` (the failed hand-over drops
/// the writer while its publisher is locked, and the drop locks it again). A probe that does
/// not return in time counts as a dead participant; its thread stays blocked on that private
/// publisher, which nothing else uses, until the process ends.
async fn participant_alive(ctx: &Context) -> bool {
    let dp = ctx.domain_participant();
    let (tx, rx) = tokio::sync::oneshot::channel();
    let spawned = std::thread::Builder::new().name("corti-stall-probe".into()).spawn(move || {
        let _ = tx.send(probe_participant(&dp));
    });
    if spawned.is_err() {
        return false;
    }
    matches!(tokio::time::timeout(PROBE_DEADLINE, rx).await, Ok(Ok(true)))
}

/// The probe of [`participant_alive`], run on its own thread.
fn probe_participant(dp: &ros2_client::dds::rustdds::DomainParticipant) -> bool {
    use ros2_client::dds::rustdds::{QosPolicyBuilder, TopicKind};
    if dp.assert_liveliness().is_err() {
        return false;
    }
    let qos = QosPolicyBuilder::new().build();
    let Ok(topic) = dp.create_topic("corti_stall_probe".into(), "corti::StallProbe".into(), &qos, TopicKind::NoKey)
    else {
        return false;
    };
    let Ok(publisher) = dp.create_publisher(&qos) else { return false };
    publisher.create_datawriter_no_key_cdr::<u8>(&topic, None).is_ok()
}

/// How long [`participant_alive`] waits for its probe.
const PROBE_DEADLINE: std::time::Duration = std::time::Duration::from_secs(2);

/// How often [`main_of`] looks at the clock to notice a stall of its own process.
const WATCHDOG_PERIOD: std::time::Duration = std::time::Duration::from_millis(100);

/// A watchdog tick this late means the process did not run (stopped, suspended): then the DDS
/// participant is checked. RustDDS ends its event loops when `epoll_wait` is interrupted, and
/// on Linux a stop and continue (SIGSTOP, SIGCONT) interrupts it even without a signal
/// handler; a node whose participant is gone would otherwise serve nothing for ever.
const STALL: std::time::Duration = std::time::Duration::from_secs(1);

/// A publisher of `T` on `topic` (resolved under `id`) with the table's QoS.
pub fn publisher<T>(node: &mut Node, id: &Identity, topic: Topic<T>) -> Result<ros2_client::Publisher<T>>
where
    T: corti_wire::names::RosType + serde::Serialize,
{
    let t = self::topic::<T>(node, id, topic.name(), topic.qos())?;
    node.create_publisher::<T>(&t, None).map_err(|e| anyhow!("publisher on {}: {e:?}", topic.name()))
}

/// A subscription to `topic` (resolved under `id`) with the table's QoS.
pub fn subscription<T>(node: &mut Node, id: &Identity, topic: Topic<T>) -> Result<ros2_client::Subscription<T>>
where
    T: corti_wire::names::RosType + serde::de::DeserializeOwned + 'static,
{
    subscription_with(node, id, topic, topic.qos())
}

/// A subscription to `topic` with QoS `q` (e.g. [`Topic::deep_qos`] for a recorder).
pub fn subscription_with<T>(
    node: &mut Node,
    id: &Identity,
    topic: Topic<T>,
    q: corti_wire::qos::Qos,
) -> Result<ros2_client::Subscription<T>>
where
    T: corti_wire::names::RosType + serde::de::DeserializeOwned + 'static,
{
    let t = self::topic::<T>(node, id, topic.name(), q)?;
    node.create_subscription::<T>(&t, Some(qos(q))).map_err(|e| anyhow!("subscription to {}: {e:?}", topic.name()))
}

/// A service server (Fast DDS mapping, ROS default QoS) of `package/Name` on `relative`.
pub fn server<Req, Resp>(
    node: &mut Node,
    id: &Identity,
    relative: &str,
    package: &str,
    name: &str,
) -> Result<ros2_client::Server<Req, Resp>>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let q = qos(corti_wire::qos::ROS_DEFAULT);
    node.create_server::<Req, Resp>(
        ros2_client::ServiceMapping::Enhanced,
        &id.resolve(relative)?,
        &ros2_client::ServiceTypeName::new(package, name),
        q.clone(),
        q,
    )
    .map_err(|e| anyhow!("service {relative}: {e:?}"))
}

/// A node's typed parameters, checked as a whole.
pub trait NodeParams: serde::de::DeserializeOwned {
    /// The parameters the node reads while it runs (`ros2 param set` changes what it does);
    /// every other one is read once at start-up, and a set of it is refused.
    const LIVE: &'static [&'static str] = &[];

    /// Ranges and consistency.
    fn check(&self) -> Result<(), params::ParamsError>;
}

/// A node a binary runs ([`main_of`]): its parameters, its default name and its body.
pub trait NodeMain: NodeParams + Clone + Send + Sized + 'static {
    /// The node's name unless `-r __node:=` renames it.
    const DEFAULT_NAME: &'static str;

    /// Checks beyond [`NodeParams::check`] that need no DDS (none by default).
    fn prepare(&self) -> Result<()> {
        Ok(())
    }

    /// The node, until `shutdown` turns true.
    fn run(
        node: Node,
        id: Identity,
        params: Self,
        shutdown: tokio::sync::watch::Receiver<bool>,
    ) -> impl std::future::Future<Output = Result<()>> + Send;
}

/// The [`NodeParams`] and [`NodeMain`] of a node's parameter type: its `validate`, its
/// default name, its body, and (optionally) a check that needs more than the ranges.
macro_rules! node_main {
    ($params:ty, $name:literal, $run:path $(, prepare = $prepare:expr)? $(, live = $live:expr)?) => {
        impl NodeParams for $params {
            $(const LIVE: &'static [&'static str] = $live;)?

            fn check(&self) -> Result<(), params::ParamsError> {
                self.validate()
            }
        }

        impl NodeMain for $params {
            const DEFAULT_NAME: &'static str = $name;

            $(fn prepare(&self) -> Result<()> {
                $prepare(self)
            })?

            fn run(
                node: Node,
                id: Identity,
                params: Self,
                shutdown: tokio::sync::watch::Receiver<bool>,
            ) -> impl std::future::Future<Output = Result<()>> + Send {
                $run(node, id, params, shutdown)
            }
        }
    };
}

// The cochlea also builds its model's configuration before the first DDS packet.
node_main!(
    cochlea::CochleaParams,
    "cochlea",
    cochlea::run,
    prepare = |p: &cochlea::CochleaParams| { p.config(corti_model::active::StapesInput::Velocity).map(|_| ()) }
);
node_main!(stimulus::StimulusParams, "stimulus", stimulus::run);
node_main!(readout::ReadoutParams, "readout", readout::run, live = &["window_s", "peak_threshold_db"]);

/// An error and its causes on one line, `outer: cause: cause`, leaving out a cause whose
/// words the line already holds (typed errors that quote their source would otherwise say
/// the same thing twice).
pub fn explain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let words = cause.to_string();
        if line.is_empty() {
            line = words;
        } else if !line.contains(&words) {
            line = format!("{line}: {words}");
        }
    }
    line
}

/// A YAML parameter value as a ROS parameter value.
pub fn to_ros(v: &serde_yaml_ng::Value) -> ros2_client::ParameterValue {
    use ros2_client::ParameterValue as P;
    use serde_yaml_ng::Value as V;
    match v {
        V::Bool(b) => P::Boolean(*b),
        V::Number(n) if n.is_i64() => P::Integer(n.as_i64().unwrap_or_default()),
        V::Number(n) => P::Double(n.as_f64().unwrap_or(f64::NAN)),
        V::String(s) => P::String(s.clone()),
        V::Sequence(items) => {
            // An empty list (the default `sound_roots`) is a list of strings, not of booleans.
            if items.is_empty() {
                P::StringArray(Vec::new())
            } else if items.iter().all(|i| matches!(i, V::Bool(_))) {
                P::BooleanArray(items.iter().filter_map(V::as_bool).collect())
            } else if items.iter().all(|i| i.as_i64().is_some()) {
                P::IntegerArray(items.iter().filter_map(V::as_i64).collect())
            } else if items.iter().all(|i| i.as_f64().is_some()) {
                P::DoubleArray(items.iter().filter_map(V::as_f64).collect())
            } else {
                P::StringArray(
                    items.iter().map(|i| serde_yaml_ng::to_string(i).unwrap_or_default().trim().to_string()).collect(),
                )
            }
        }
        _ => P::NotSet,
    }
}

/// A ROS parameter value as YAML.
pub fn from_ros(p: &ros2_client::ParameterValue) -> serde_yaml_ng::Value {
    use ros2_client::ParameterValue as P;
    use serde_yaml_ng::Value as V;
    match p {
        P::NotSet => V::Null,
        P::Boolean(b) => V::Bool(*b),
        P::Integer(i) => V::Number((*i).into()),
        P::Double(d) => V::Number((*d).into()),
        P::String(s) => V::String(s.clone()),
        P::ByteArray(b) => V::Sequence(b.iter().map(|&x| V::Number(u64::from(x).into())).collect()),
        P::BooleanArray(b) => V::Sequence(b.iter().map(|&x| V::Bool(x)).collect()),
        P::IntegerArray(a) => V::Sequence(a.iter().map(|&x| V::Number(x.into())).collect()),
        P::DoubleArray(a) => V::Sequence(a.iter().map(|&x| V::Number(x.into())).collect()),
        P::StringArray(a) => V::Sequence(a.iter().map(|x| V::String(x.clone())).collect()),
    }
}

impl Identity {
    /// Creates the node with `/rosout` and the ROS parameter services: every merged parameter
    /// is declared with its value; `ros2 param set` of one of the node's live parameters
    /// ([`NodeParams::LIVE`]) is checked against the whole typed set `T` (a wrong type or a
    /// value out of range is refused with the key and the bound); a set of any other
    /// parameter is refused as start-up only (it would be read back but never used, and the
    /// stimulus node's `sound_roots` must not be widened over the network), and undeclared
    /// names are refused.
    pub fn node_with_params<T: NodeParams + 'static>(&self, ctx: &Context) -> Result<Node> {
        let nn = NodeName::new(&self.namespace, &self.name).map_err(|e| anyhow!("node name {}: {e:?}", self.name))?;
        let current = std::sync::Arc::new(std::sync::Mutex::new(self.params.clone()));
        let node_name = self.name.clone();
        let mut opts =
            NodeOptions::new().enable_rosout(true).start_parameter_services(true).allow_undeclared_parameters(false);
        for (k, v) in &self.params {
            opts = opts.declare_parameter(k, to_ros(v));
        }
        let for_check = current.clone();
        // The declarations at node creation pass through the validator too.
        let created = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let running = created.clone();
        let validator = move |name: &str, value: &ros2_client::ParameterValue| -> Result<(), String> {
            let mut m = for_check.lock().map_err(|_| "parameter lock".to_string())?.clone();
            if !m.contains_key(name) {
                return Err(format!("unknown parameter `{name}`"));
            }
            if running.load(std::sync::atomic::Ordering::Acquire) && !T::LIVE.contains(&name) {
                return Err(format!(
                    "parameter `{name}` is read once at start-up and cannot change while the node runs: \
                     restart it with -p {name}:=VALUE (live: {})",
                    if T::LIVE.is_empty() { "none".to_string() } else { T::LIVE.join(", ") }
                ));
            }
            m.insert(name.to_string(), from_ros(value));
            let typed: T = params::typed(&node_name, &m).map_err(|e| e.to_string())?;
            typed.check().map_err(|e| e.to_string())
        };
        let for_set = current;
        let set_action = move |name: &str, value: &ros2_client::ParameterValue| -> Result<(), String> {
            if let Ok(mut m) = for_set.lock() {
                m.insert(name.to_string(), from_ros(value));
            }
            Ok(())
        };
        opts = opts.parameter_validator(Box::new(validator)).parameter_set_action(Box::new(set_action));
        let node = ctx.new_node(nn, opts).map_err(|e| anyhow!("creating node {}: {e:?}", self.name))?;
        created.store(true, std::sync::atomic::Ordering::Release);
        Ok(node)
    }
}

/// Counters a node reports on `/diagnostics` once a second: each `(key, counter)` pair, and
/// WARN while any of the `warn_on` counters grew in the last second.
#[derive(Debug, Clone, Default)]
pub struct Counters(std::sync::Arc<std::sync::Mutex<Vec<(String, u64)>>>);

impl Counters {
    /// Adds `by` to `key`.
    pub fn add(&self, key: &str, by: u64) {
        if let Ok(mut v) = self.0.lock() {
            match v.iter_mut().find(|(k, _)| k == key) {
                Some((_, c)) => *c += by,
                None => v.push((key.to_string(), by)),
            }
        }
    }

    /// Sets `key` to `value`.
    pub fn set(&self, key: &str, value: u64) {
        if let Ok(mut v) = self.0.lock() {
            match v.iter_mut().find(|(k, _)| k == key) {
                Some((_, c)) => *c = value,
                None => v.push((key.to_string(), value)),
            }
        }
    }

    fn snapshot(&self) -> Vec<(String, u64)> {
        self.0.lock().map(|v| v.clone()).unwrap_or_default()
    }
}

/// Publishes `counters` on `/diagnostics` as `<ns>/<node>: <component>` every second until
/// `shutdown`.
pub fn spawn_diagnostics(
    node: &mut Node,
    id: &Identity,
    component: &str,
    counters: Counters,
    warn_on: &'static [&'static str],
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<tokio::task::JoinHandle<()>> {
    use corti_wire::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
    let publisher = publisher(node, id, corti_wire::topics::DIAGNOSTICS)?;
    let name = format!("{}/{}: {component}", id.namespace.trim_end_matches('/'), id.name);
    let hardware_id = format!("corti_{}", id.name);
    Ok(tokio::spawn(async move {
        let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
        let mut before: Vec<(String, u64)> = Vec::new();
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = shutdown.changed() => break,
            }
            let now = counters.snapshot();
            let grew: Vec<String> = now
                .iter()
                .filter(|(k, v)| warn_on.contains(&k.as_str()) && before.iter().all(|(b, old)| b != k || old < v))
                .map(|(k, _)| k.clone())
                .collect();
            let (level, message) = if grew.is_empty() {
                (DiagnosticStatus::OK, "ok".to_string())
            } else {
                (DiagnosticStatus::WARN, format!("in the last second: more {}", grew.join(", ")))
            };
            let values = now.iter().map(|(k, v)| KeyValue { key: k.clone(), value: v.to_string() }).collect();
            let status =
                DiagnosticStatus { level, name: name.clone(), message, hardware_id: hardware_id.clone(), values };
            let _ = publisher.async_publish(DiagnosticArray { header: Default::default(), status: vec![status] }).await;
            before = now;
        }
    }))
}
