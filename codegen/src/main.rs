//! threepiece-codegen: IR (JSON, from `model/`) -> the Rust crate in `generated/`.
//!
//! ```text
//! threepiece-codegen --ir generated/ir --out generated [--chunk 20000]
//! ```
//!
//! For every `<model>__model.json` in the IR folder it emits `src/<model>/mod.rs` (names of the state layout,
//! parameters, track inputs and elements) and one file per function listed there; `src/lib.rs` holds a registry of
//! all functions for generic callers (the golden-vector tests). The output is formatted with prettyplease and
//! written atomically; the same IR gives the same bytes.

mod emit;
mod ir;

use anyhow::{bail, Context, Result};
use proc_macro2::TokenStream;
use quote::{format_ident, quote};
use serde_json::Value;
use std::path::{Path, PathBuf};

const VERSION: &str = env!("CARGO_PKG_VERSION");

/// FNV-1a (64 bit) of a text: a short fingerprint for provenance (not a security hash; no dependency for 10 lines).
fn fnv64(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The generator's own fingerprint: its sources, so that generated files say which revision of the generator made them.
fn generator_fingerprint() -> String {
    fnv64(concat!(
        include_str!("main.rs"),
        include_str!("emit.rs"),
        include_str!("ir.rs")
    ))
}

struct Args {
    ir: PathBuf,
    out: PathBuf,
    chunk: usize,
}

fn parse_args() -> Result<Args> {
    let mut ir = PathBuf::from("generated/ir");
    let mut out = PathBuf::from("generated");
    let mut chunk = 20000usize;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--ir" => ir = it.next().context("--ir needs a folder")?.into(),
            "--out" => out = it.next().context("--out needs a folder")?.into(),
            "--chunk" => {
                chunk = it
                    .next()
                    .context("--chunk needs a number")?
                    .parse()
                    .context("--chunk")?
            }
            "-h" | "--help" => {
                println!("threepiece-codegen --ir IR_DIR --out CRATE_DIR [--chunk N]\n\nTurns the JSON IR exported by model/ into the Rust crate threepiece-generated.");
                std::process::exit(0);
            }
            other => bail!("unknown argument `{other}` (see --help)"),
        }
    }
    Ok(Args { ir, out, chunk })
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

fn format_file(tokens: TokenStream, what: &str) -> Result<String> {
    let file: syn::File =
        syn::parse2(tokens).with_context(|| format!("generated tokens of {what} do not parse"))?;
    Ok(prettyplease::unparse(&file))
}

/// One generated function's file: its header `doc`, the lints its straight-line code trips, its tokens.
fn function_file(doc: &str, body: TokenStream, what: &str) -> Result<String> {
    format_file(
        quote! {
            #![doc = #doc]
            #![allow(clippy::all, unused_parens, unused_variables, non_snake_case, clippy::excessive_precision, dead_code)]
            #body
        },
        what,
    )
}

fn lit(n: usize) -> proc_macro2::Literal {
    emit::lit(n)
}

/// Constants for the model's metadata: strings, numbers and string arrays; nested objects get a prefix;
/// the parameter list becomes `PARAMS: [ParamInfo; N]`.
fn meta_consts(prefix: &str, v: &Value, out: &mut Vec<TokenStream>) -> Result<()> {
    let Value::Object(map) = v else { return Ok(()) };
    for (k, val) in map {
        let name = if prefix.is_empty() {
            k.to_uppercase()
        } else {
            format!("{}_{}", prefix, k.to_uppercase())
        };
        let id = format_ident!("{}", name);
        match val {
            Value::String(s) => out.push(quote!(pub const #id: &str = #s;)),
            Value::Number(n) => {
                let x = n.as_f64().context("number")?;
                let t = emit::float_tokens(x);
                out.push(quote!(pub const #id: f64 = #t;));
            }
            Value::Array(a) if k == "params" => {
                let n = lit(a.len());
                let mut items = Vec::new();
                for p in a {
                    let s = |f: &str| p.get(f).and_then(Value::as_str).unwrap_or("").to_string();
                    let (pn, unit, desc) = (s("name"), s("unit"), s("description"));
                    let c = match s("constraint").as_str() {
                        "positive" => quote!(crate::Constraint::Positive),
                        "nonnegative" => quote!(crate::Constraint::Nonnegative),
                        "any" => quote!(crate::Constraint::Any),
                        other => bail!("parameter {pn}: unknown constraint `{other}`"),
                    };
                    items.push(quote!(crate::ParamInfo { name: #pn, unit: #unit, constraint: #c, description: #desc }));
                }
                out.push(quote!(
                    /// The parameter vector `p`, in order: name (`section.key` of the TOML file), unit, constraint.
                    pub const PARAMS: [crate::ParamInfo; #n] = [#(#items),*];
                    pub const N_PARAMS: usize = #n;
                ));
            }
            Value::Array(a) if a.iter().all(Value::is_string) => {
                let n = lit(a.len());
                let items: Vec<&str> = a.iter().filter_map(Value::as_str).collect();
                out.push(quote!(pub const #id: [&str; #n] = [#(#items),*];));
            }
            Value::Object(_) => meta_consts(&name, val, out)?,
            _ => {}
        }
    }
    Ok(())
}

/// `carbody.mass` -> `CARBODY_MASS`, `sideframe_1L` -> `SIDEFRAME_1L`: the constant naming an index.
fn const_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect()
}

fn string_list<'a>(v: &'a Value, key: &str) -> Option<Vec<&'a str>> {
    v.get(key)?.as_array()?.iter().map(Value::as_str).collect()
}

/// The typed seam to the hand-written runtime: counts and indices taken from the model, so that a renamed body,
/// parameter or element component fails to compile instead of failing (or defaulting) at run time.
/// - `N_BODIES`, `N_DOF` and `pub mod body` (index of each body in the state vector, 6 coordinates each);
/// - `pub mod param` (index of each parameter in `p`);
/// - `pub mod element`: per group (`adapters`, `wedges`, ...) the index of each element's first component in the
///   element vector (`ADAPTERS: [usize; 8]`), the number of components (`ADAPTER_COMPONENTS`) and each component's
///   offset inside its element (`ADAPTER_NORMAL_FORCE`).
fn index_consts(meta: &Value, out: &mut Vec<TokenStream>) -> Result<()> {
    if let Some(bodies) = string_list(meta, "bodies") {
        let n = lit(bodies.len());
        let states = string_list(meta, "state_names").context("state_names")?;
        let ndof = lit(states.len());
        let per_body = states.len() / bodies.len().max(1);
        let items = bodies.iter().enumerate().map(|(i, b)| {
            let id = format_ident!("{}", const_name(b));
            let doc = format!(
                " Body `{b}`: its coordinates are q[{} .. {}].",
                per_body * i,
                per_body * (i + 1)
            );
            let i = lit(i);
            quote!(#[doc = #doc] pub const #id: usize = #i;)
        });
        out.push(quote! {
            /// Number of bodies.
            pub const N_BODIES: usize = #n;
            /// Number of degrees of freedom: the length of q (`STATE_NAMES`).
            pub const N_DOF: usize = #ndof;
            /// Index of each body in the state vector.
            pub mod body { #(#items)* }
        });
    }
    if let Some(params) = meta.get("params").and_then(Value::as_array) {
        let mut items = Vec::new();
        for (i, p) in params.iter().enumerate() {
            let name = p
                .get("name")
                .and_then(Value::as_str)
                .context("params[].name")?;
            let id = format_ident!("{}", const_name(name));
            let (i, doc) = (lit(i), format!(" `{name}`"));
            items.push(quote!(#[doc = #doc] pub const #id: usize = #i;));
        }
        out.push(quote! {
            /// Index of each parameter in the parameter vector `p` (the order of `PARAMS`).
            pub mod param { #(#items)* }
        });
    }
    if let Some(el) = meta.get("elements").and_then(Value::as_object) {
        let names = string_list(meta.get("elements").context("elements")?, "names")
            .context("elements.names")?;
        let mut items = Vec::new();
        for (key, comps) in el {
            let Some(group) = key.strip_suffix("_components") else {
                continue;
            };
            let comps: Vec<&str> = comps
                .as_array()
                .context("element components")?
                .iter()
                .filter_map(Value::as_str)
                .collect();
            let members = string_list(
                meta.get("elements").context("elements")?,
                &format!("{group}s"),
            )
            .with_context(|| format!("elements.{group}s"))?;
            let g = const_name(group);
            for (k, c) in comps.iter().enumerate() {
                let id = format_ident!("{g}_{}", const_name(c));
                let (k, doc) = (
                    lit(k),
                    format!(" Offset of component `{c}` in a {group} element."),
                );
                items.push(quote!(#[doc = #doc] pub const #id: usize = #k;));
            }
            let nc = lit(comps.len());
            let id = format_ident!("{g}_COMPONENTS");
            items.push(quote!(pub const #id: usize = #nc;));
            let mut starts = Vec::new();
            for m in &members {
                let first = format!(
                    "{m}.{}",
                    comps.first().context("an element without components")?
                );
                let at = names.iter().position(|n| *n == first).with_context(|| {
                    format!("element component {first} is not in elements.names")
                })?;
                starts.push(lit(at));
            }
            let n = lit(members.len());
            let id = format_ident!("{}S", g);
            let doc = format!(" Index of each {group}'s first component in the element vector.");
            items.push(quote!(#[doc = #doc] pub const #id: [usize; #n] = [#(#starts),*];));
        }
        out.push(quote! {
            /// The element vector's layout: each group's element starts, component counts and offsets.
            pub mod element { #(#items)* }
        });
    }
    Ok(())
}

/// The fixed-model builds of `model`: for each `<model>__fixed_<name>.json` in the IR folder (a parameter file's
/// values, written by the exporter's `--fixed`), the listed functions with their parameter input folded into
/// constants, as the module `<model>::fixed_<name>` (`P`, `SOURCE`, `matches`, and one module per function).
fn fixed_builds(args: &Args, model: &str, sources: &str) -> Result<Vec<TokenStream>> {
    let prefix = format!("{model}__fixed_");
    let mut specs: Vec<PathBuf> = std::fs::read_dir(&args.ir)
        .with_context(|| format!("reading IR folder {}", args.ir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&prefix) && n.ends_with(".json"))
        })
        .collect();
    specs.sort();
    let mut mods = Vec::new();
    for spec_path in specs {
        let spec = ir::read_json(&spec_path)?;
        let field = |k: &str| {
            spec.get(k)
                .with_context(|| format!("{}: `{k}`", spec_path.display()))
        };
        let name = field("name")?
            .as_str()
            .context("fixed build: `name`")?
            .to_string();
        let source = field("source")?
            .as_str()
            .context("fixed build: `source`")?
            .to_string();
        let input = field("input")?
            .as_str()
            .context("fixed build: `input`")?
            .to_string();
        let values: Vec<f64> = field("values")?
            .as_array()
            .context("fixed build: `values`")?
            .iter()
            .map(|v| v.as_str().and_then(ir::parse_repr))
            .collect::<Option<_>>()
            .context("fixed build: `values` must be float reprs")?;
        let funcs: Vec<String> = field("functions")?
            .as_array()
            .context("fixed build: `functions`")?
            .iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect();
        let dir = args
            .out
            .join("src")
            .join(model)
            .join(format!("fixed_{name}"));
        let mut fmods = Vec::new();
        for fname in &funcs {
            let fpath = args.ir.join(format!("{model}__{fname}.json"));
            let f = ir::read_function(&fpath)?.fold_input(&input, &values)?;
            let ir_text = std::fs::read_to_string(&fpath)
                .with_context(|| format!("reading {}", fpath.display()))?;
            let em = emit::emit_function(&f, args.chunk)?;
            let doc = format!(
                " `{model}::fixed_{name}::{fname}`: `{model}::{fname}` with `{input}` fixed to the values of `{source}`, \
                 generated by threepiece-codegen {VERSION} (generator fnv64 {}) from `ir/{model}__{fname}.json` \
                 (fnv64 {}; model sources sha256 {sources}; CasADi {}), {} operations, {} chunk(s), work array {}. \
                 Do not edit: change `model/` and regenerate.",
                generator_fingerprint(),
                fnv64(&ir_text),
                f.casadi_version,
                em.n_ops,
                em.n_chunks,
                em.n_work
            );
            let text = function_file(&doc, em.tokens, fname)?;
            write_atomic(&dir.join(format!("{fname}.rs")), &text)?;
            let m = format_ident!("{}", fname);
            fmods.push(quote!(pub mod #m;));
            eprintln!(
                "{model}.fixed_{name}.{fname}: {} ops, {} chunks",
                em.n_ops, em.n_chunks
            );
        }
        let n = lit(values.len());
        let vals: Vec<TokenStream> = values.iter().map(|&x| emit::float_tokens(x)).collect();
        let mdoc = format!(
            " The fixed-model build of `{model}` for `{source}`: its functions with the parameter vector folded into \
             constants. Used when a run's parameters equal [`P`] exactly. Generated by threepiece-codegen {VERSION}. \
             Do not edit."
        );
        let text = format_file(
            quote! {
                #![doc = #mdoc]
                #(#fmods)*
                /// The parameter file the values come from.
                pub const SOURCE: &str = #source;
                /// The parameter vector folded into the functions.
                pub const P: [f64; #n] = [#(#vals),*];
                /// True when `p` is this build's parameter vector, value for value.
                pub fn matches(p: &[f64]) -> bool {
                    p.len() == P.len() && p.iter().zip(P.iter()).all(|(a, b)| a.to_bits() == b.to_bits())
                }
            },
            "fixed mod.rs",
        )?;
        write_atomic(&dir.join("mod.rs"), &text)?;
        let mid = format_ident!("fixed_{}", name);
        mods.push(quote!(pub mod #mid;));
    }
    Ok(mods)
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let mut models: Vec<PathBuf> = std::fs::read_dir(&args.ir)
        .with_context(|| format!("reading IR folder {}", args.ir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with("__model.json"))
        })
        .collect();
    models.sort();
    if models.is_empty() {
        bail!(
            "{}: no <model>__model.json found (run the exporter first: see README)",
            args.ir.display()
        );
    }
    let mut lib_mods = Vec::new();
    let mut registry = Vec::new();
    for mpath in &models {
        let meta = ir::read_json(mpath)?;
        let model = meta
            .get("model")
            .and_then(Value::as_str)
            .context("model.json: `model`")?
            .to_string();
        let functions: Vec<String> = meta
            .get("functions")
            .and_then(Value::as_array)
            .context("model.json: `functions`")?
            .iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect();
        let mut consts = Vec::new();
        meta_consts("", &meta, &mut consts)?;
        index_consts(&meta, &mut consts)?;
        let sources = meta
            .get("model_sources_sha256")
            .and_then(Value::as_str)
            .unwrap_or("(not recorded)")
            .to_string();
        let fingerprint = generator_fingerprint();
        consts.push(quote! {
            /// Fingerprint (FNV-1a 64) of the generator's sources that emitted this model.
            pub const GENERATOR_FINGERPRINT: &str = #fingerprint;
        });
        let mut mods = Vec::new();
        let mut summary = String::new();
        for fname in &functions {
            let fpath = args.ir.join(format!("{model}__{fname}.json"));
            let f = ir::read_function(&fpath)?;
            let ir_text = std::fs::read_to_string(&fpath)
                .with_context(|| format!("reading {}", fpath.display()))?;
            let em = emit::emit_function(&f, args.chunk)?;
            let doc = format!(
                " `{model}::{fname}`: generated by threepiece-codegen {VERSION} (generator fnv64 {}) from \
                 `ir/{model}__{fname}.json` (fnv64 {}; model sources sha256 {}; CasADi {}), {} operations, {} chunk(s), \
                 work array {}. Do not edit: change `model/` and regenerate.",
                generator_fingerprint(),
                fnv64(&ir_text),
                sources,
                f.casadi_version,
                em.n_ops,
                em.n_chunks,
                em.n_work
            );
            let text = function_file(&doc, em.tokens, fname)?;
            write_atomic(
                &args
                    .out
                    .join("src")
                    .join(&model)
                    .join(format!("{fname}.rs")),
                &text,
            )?;
            let m = format_ident!("{}", fname);
            mods.push(quote!(pub mod #m;));
            let (mid, fid) = (model.as_str(), fname.as_str());
            let mident = format_ident!("{}", model);
            registry.push(quote!(crate::FunctionInfo {
                model: #mid,
                name: #fid,
                inputs: &#mident::#m::INPUTS,
                outputs: &#mident::#m::OUTPUTS,
                n_work: #mident::#m::N_WORK,
                n_ops: #mident::#m::N_OPS,
                eval: #mident::#m::eval_dyn,
            }));
            summary.push_str(&format!(
                "{model}.{fname}: {} ops, {} chunks\n",
                em.n_ops, em.n_chunks
            ));
        }
        eprint!("{summary}");
        mods.extend(fixed_builds(&args, &model, &sources)?);
        let desc = meta
            .get("description")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let mdoc = format!(
            " Model `{model}`: {desc}.\n\n Generated by threepiece-codegen {VERSION} from `ir/{model}__model.json`. Do not edit."
        );
        let text = format_file(
            quote! {
                #![doc = #mdoc]
                #(#mods)*
                #(#consts)*
            },
            "mod.rs",
        )?;
        write_atomic(&args.out.join("src").join(&model).join("mod.rs"), &text)?;
        let mident = format_ident!("{}", model);
        lib_mods.push(quote!(pub mod #mident;));
    }
    let n_fun = lit(registry.len());
    let libdoc = format!(
        " Generated by threepiece-codegen {VERSION} from the IR in `ir/`: the model functions, their sizes and sparsity, \
         and the names of their inputs. Do not edit: change `model/` or `codegen/` and regenerate (see README)."
    );
    let lib = quote! {
        #![doc = #libdoc]
        #![allow(clippy::all)]
        #(#lib_mods)*

        /// What a parameter value must satisfy.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Constraint {
            /// strictly greater than zero
            Positive,
            /// zero or greater
            Nonnegative,
            /// any finite value
            Any,
        }

        /// One entry of a model's parameter vector.
        #[derive(Debug, Clone, Copy)]
        pub struct ParamInfo {
            pub name: &'static str,
            pub unit: &'static str,
            pub constraint: Constraint,
            pub description: &'static str,
        }

        /// A generated function, callable on slices (for generic callers such as the golden-vector tests).
        #[derive(Clone, Copy)]
        pub struct FunctionInfo {
            pub model: &'static str,
            pub name: &'static str,
            pub inputs: &'static [(&'static str, usize)],
            pub outputs: &'static [(&'static str, usize)],
            pub n_work: usize,
            pub n_ops: usize,
            eval: fn(&[&[f64]], &mut [&mut [f64]], &mut [f64]),
        }

        /// A slice of the wrong length was passed to [`FunctionInfo::call`].
        #[derive(Debug, Clone, PartialEq, Eq)]
        pub struct SizeError {
            pub function: &'static str,
            pub argument: String,
            pub expected: usize,
            pub got: usize,
        }

        impl std::fmt::Display for SizeError {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{}: argument `{}` has {} entries, expected {}", self.function, self.argument, self.got, self.expected)
            }
        }

        impl std::error::Error for SizeError {}

        impl FunctionInfo {
            /// Evaluates the function after checking the length of every argument.
            pub fn call(&self, inputs: &[&[f64]], outputs: &mut [&mut [f64]], work: &mut [f64]) -> Result<(), SizeError> {
                let err = |argument: &str, expected: usize, got: usize| SizeError { function: self.name, argument: argument.to_string(), expected, got };
                if inputs.len() != self.inputs.len() {
                    return Err(err("(number of inputs)", self.inputs.len(), inputs.len()));
                }
                if outputs.len() != self.outputs.len() {
                    return Err(err("(number of outputs)", self.outputs.len(), outputs.len()));
                }
                for ((name, n), x) in self.inputs.iter().zip(inputs) {
                    if x.len() != *n { return Err(err(name, *n, x.len())); }
                }
                for ((name, n), x) in self.outputs.iter().zip(outputs.iter()) {
                    if x.len() != *n { return Err(err(name, *n, x.len())); }
                }
                if work.len() != self.n_work {
                    return Err(err("work", self.n_work, work.len()));
                }
                (self.eval)(inputs, outputs, work);
                Ok(())
            }
        }

        /// Every generated function.
        pub static FUNCTIONS: [FunctionInfo; #n_fun] = [#(#registry),*];

        /// The generated function `model.name`, if there is one.
        pub fn find(model: &str, name: &str) -> Option<&'static FunctionInfo> {
            FUNCTIONS.iter().find(|f| f.model == model && f.name == name)
        }
    };
    write_atomic(
        &args.out.join("src").join("lib.rs"),
        &format_file(lib, "lib.rs")?,
    )?;
    let cargo = format!(
        "# Generated by threepiece-codegen {VERSION}. Do not edit.\n[package]\nname = \"threepiece-generated\"\nversion = \"0.1.0\"\nedition = \"2021\"\nlicense = \"MIT OR Apache-2.0\"\ndescription = \"Model functions of threepiece, emitted from CasADi by threepiece-codegen\"\n\n[lib]\npath = \"src/lib.rs\"\ndoctest = false\ntest = false\n\n[dependencies]\nlibm = \"0.2\"\n"
    );
    write_atomic(&args.out.join("Cargo.toml"), &cargo)?;
    write_atomic(
        &args.out.join("rustfmt.toml"),
        "# Generated by threepiece-codegen. The code is formatted by prettyplease when it is emitted; rustfmt must\n\
         # leave it as it is (scripts/regen --check compares bytes).\ndisable_all_formatting = true\n",
    )?;
    Ok(())
}
