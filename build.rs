//! Links the C++ runtime that the prebuilt ISPC BC6H kernels need (only with the `bc6h` feature).

fn main() {
    if std::env::var_os("CARGO_FEATURE_BC6H").is_some() {
        println!("cargo:rustc-link-lib=stdc++");
    }
}
