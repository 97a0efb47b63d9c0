//! `sadp-tui`: the SADP operator workstation. Built by issue 8; until then it says so.

fn main() -> anyhow::Result<()> {
    anyhow::bail!("sadp-tui: the workstation is not built yet (issue 8); see README.md")
}
