//! `nncomp-controller`: the controller process. Its transport and loop arrive with the
//! two-process issue; until then it only says so.

fn main() {
    eprintln!("nncomp-controller: the two-process controller is not built yet; use `nncomp sim`");
    std::process::exit(2);
}
