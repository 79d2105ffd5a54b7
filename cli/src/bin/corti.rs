//! `corti`: simulate the active cochlea, draw its figures, measure its speed.

use anyhow::Result;
use clap::Parser;

use corti::cli::{BenchCommand, Cli, Command, SecurityCommand};

fn run(cli: &Cli) -> Result<()> {
    match &cli.command {
        Command::Simulate(args) => corti::simulate::simulate(args),
        Command::Bench { what: BenchCommand::Active(args) } => corti_bench::active::bench_active(args),
        Command::Stability(args) => corti::simulate::stability(args),
        Command::Levels(args) => corti::levels::run(args),
        Command::Fe(args) => corti::fe::run(args),
        Command::Launch(args) => corti_ros::launch::from_cli(args),
        Command::Record(args) => corti_ros::record::from_cli(args),
        Command::Bench { what: BenchCommand::Fe(args) } => corti_bench::fe::bench(args),
        Command::Bench { what: BenchCommand::Pipeline(args) } => corti_bench::pipeline::from_cli_pipeline(args),
        Command::Bench { what: BenchCommand::Frames(args) } => corti_bench::pipeline::from_cli_frames(args),
        Command::Bench { what: BenchCommand::Soak(args) } => corti_bench::soak::from_cli(args),
        Command::Bench { what: BenchCommand::Neural(args) } => corti_bench::neural::bench(args),
        Command::Security { what } => security(what),
        Command::Neural(args) => corti::neural::run(args),
        Command::Dpoae(args) => corti::dpoae::run(args),
        Command::Teoae(args) => corti::teoae::run(args),
    }
}

/// `corti security`: makes the keystore or enclave and says where.
fn security(what: &SecurityCommand) -> Result<()> {
    use corti_ros::security;
    match what {
        SecurityCommand::CreateKeystore { dir } => {
            security::create_keystore(dir)?;
            println!("keystore {}: authority in public/ and private/, governance in enclaves/", dir.display());
        }
        SecurityCommand::CreateEnclave { dir, name, topics } => {
            let at = security::create_enclave(dir, name, topics)?;
            println!("enclave {name}: {} (topics {})", at.display(), topics.join(","));
        }
    }
    Ok(())
}

/// `corti … | head`: when the reader closes stdout, the command ends quietly with status 141
/// (what SIGPIPE gives a C tool), not with a panic and its backtrace.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() {
    quiet_on_broken_pipe();
    let cli = Cli::parse();
    if let Err(e) = run(&cli) {
        eprintln!("error: {}", corti_ros::explain(&e));
        std::process::exit(1);
    }
}
