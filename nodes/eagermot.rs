//! `eagermot`: the offline and umbrella command line (track, eval, demo).

fn main() -> anyhow::Result<()> {
    Ok(())
}
