//! Output files: atomic writes and plots (SVG). Only the CLI and this module touch the file system for results.

use std::path::{Path, PathBuf};

/// What can go wrong writing an output: typed, each naming what it was writing.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("plot `{title}`: {message}")]
    Plot { title: String, message: String },
    #[error("SVG to PNG: the SVG does not parse")]
    Svg(#[from] resvg::usvg::Error),
    #[error("SVG to PNG: the image is empty ({width} x {height} pixels)")]
    EmptyImage { width: u32, height: u32 },
    #[error("SVG to PNG: cannot encode the PNG")]
    PngEncode(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("{}: cannot write", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot write Parquet", path.display())]
    Parquet {
        path: PathBuf,
        #[source]
        source: parquet::errors::ParquetError,
    },
    #[error("{}: cannot write Parquet", path.display())]
    ParquetIo {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Writes `text` to `path` through a temporary file and a rename, so that a reader never sees half a file.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    write_atomic_bytes(path, text.as_bytes())
}

/// One line of a plot.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
}

/// Named point lists in the order their names first came: `point` joins the list of `name`, which starts if new
/// (a plot's lines collected from rows in any order).
pub fn push_named(lines: &mut Vec<(String, Vec<(f64, f64)>)>, name: String, point: (f64, f64)) {
    match lines.iter_mut().find(|l| l.0 == name) {
        Some(l) => l.1.push(point),
        None => lines.push((name, vec![point])),
    }
}

/// Named point lists as the series of a plot, one per list, in their order.
pub fn named_series(lines: &[(String, Vec<(f64, f64)>)]) -> Vec<Series<'_>> {
    lines
        .iter()
        .map(|(n, p)| Series {
            name: n,
            points: p.clone(),
        })
        .collect()
}

/// A line plot as SVG text: title, axis labels with units, one line per series, a legend.
pub fn line_plot_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, OutputError> {
    plot_svg(title, x_label, y_label, series, false)
}

/// As [`line_plot_svg`], with a dot per point instead of lines (root loci, sweeps).
pub fn scatter_plot_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, OutputError> {
    plot_svg(title, x_label, y_label, series, true)
}

fn plot_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    dots: bool,
) -> Result<String, OutputError> {
    use plotters::prelude::*;
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(OutputError::Plot {
            title: title.to_string(),
            message: "no finite data".into(),
        });
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = if y1 > y0 { 0.05 * (y1 - y0) } else { 1.0 };
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 540)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| OutputError::Plot {
            title: title.to_string(),
            message: e.to_string(),
        };
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(e)?;
        let colours = [RED, BLUE, GREEN, BLACK, MAGENTA, CYAN];
        for (k, s) in series.iter().enumerate() {
            let c = colours[k % colours.len()];
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .cloned()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let drawn = if dots {
                chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 2, c.filled())))
                    .map_err(e)?
            } else {
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(e)?
            };
            drawn.label(s.name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// A tornado plot as SVG text: one horizontal bar per (label, value), in the order given (the first at the top),
/// red for positive values, blue for negative, about a zero line.
pub fn tornado_svg(
    title: &str,
    x_label: &str,
    bars: &[(String, f64)],
) -> Result<String, OutputError> {
    use plotters::prelude::*;
    let m = bars
        .iter()
        .map(|b| b.1.abs())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    if bars.is_empty() || m == 0.0 {
        return Err(OutputError::Plot {
            title: title.to_string(),
            message: "no finite non-zero bar".into(),
        });
    }
    let n = bars.len();
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (900, 120 + 36 * n as u32)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| OutputError::Plot {
            title: title.to_string(),
            message: e.to_string(),
        };
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(260)
            .build_cartesian_2d(-1.1 * m..1.1 * m, (0..n as i32).into_segmented())
            .map_err(e)?;
        // segment j (from the bottom) holds bar n - 1 - j, so the first bar is at the top
        let label = |y: &SegmentValue<i32>| match y {
            SegmentValue::CenterOf(j) if (*j as usize) < n => bars[n - 1 - *j as usize].0.clone(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_labels(n)
            .y_label_formatter(&label)
            .disable_y_mesh()
            .draw()
            .map_err(e)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(k, (_, v))| {
                let j = (n - 1 - k) as i32;
                let c = if *v >= 0.0 { RED } else { BLUE };
                let mut r = Rectangle::new(
                    [
                        (0.0, SegmentValue::Exact(j)),
                        (*v, SegmentValue::Exact(j + 1)),
                    ],
                    c.mix(0.8).filled(),
                );
                r.set_margin(4, 4, 0, 0);
                r
            }))
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// DejaVu Sans (data/fonts, Bitstream Vera licence), so that PNG plots have text on any machine.
const FONT: &[u8] = include_bytes!("../data/fonts/DejaVuSans.ttf");

/// Renders an SVG plot to PNG bytes (resvg), with the bundled font for all text.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, OutputError> {
    use resvg::{tiny_skia, usvg};
    let mut db = usvg::fontdb::Database::new();
    db.load_font_data(FONT.to_vec());
    db.set_sans_serif_family("DejaVu Sans");
    let opt = usvg::Options {
        fontdb: std::sync::Arc::new(db),
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt)?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).ok_or(OutputError::EmptyImage {
            width: size.width(),
            height: size.height(),
        })?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap
        .encode_png()
        .map_err(|e| OutputError::PngEncode(Box::new(e)))
}

/// Writes bytes atomically (temporary file, rename).
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(d) = path.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d)?;
        }
    }
    let tmp = temp_path(path);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// A temporary file beside `path`, unique to this process and call (`<path>.<pid>.<n>.tmp`), so that two writers of
/// the same file never share one.
pub fn temp_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(
        ".{}.{}.tmp",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    PathBuf::from(tmp)
}

/// Writes a plot as `<stem>.svg` and `<stem>.png`.
pub fn write_plot(stem: &Path, svg: &str) -> Result<(), OutputError> {
    let with = |ext: &str| {
        let mut p = stem.as_os_str().to_owned();
        p.push(ext);
        std::path::PathBuf::from(p)
    };
    let io = |path: PathBuf| move |source| OutputError::Io { path, source };
    write_atomic(&with(".svg"), svg).map_err(io(with(".svg")))?;
    let png = svg_to_png(svg)?;
    write_atomic_bytes(&with(".png"), &png).map_err(io(with(".png")))
}

/// A column of a Parquet table: doubles that are all present, or optional doubles or UTF-8 texts (None: null).
pub enum ParquetColumn<'a> {
    Double(Vec<f64>),
    OptionalDouble(&'a [Option<f64>]),
    OptionalText(&'a [Option<String>]),
}

/// Writes a table of f64 columns as Parquet (one row group, plain encoding, no compression; pandas and polars read
/// it), through a temporary file and a rename. `header` names the columns, `rows` holds the values row by row.
pub fn write_parquet_atomic(
    path: &Path,
    header: &[String],
    rows: &[Vec<f64>],
) -> Result<(), OutputError> {
    let columns: Vec<ParquetColumn> = (0..header.len())
        .map(|j| {
            ParquetColumn::Double(
                rows.iter()
                    .map(|r| r.get(j).copied().unwrap_or(f64::NAN))
                    .collect(),
            )
        })
        .collect();
    write_parquet_columns(path, "history", header, &columns)
}

/// Writes named columns as a Parquet table `schema` (one row group, plain encoding, no compression), through a
/// temporary file and a rename.
pub fn write_parquet_columns(
    path: &Path,
    schema: &str,
    names: &[String],
    columns: &[ParquetColumn],
) -> Result<(), OutputError> {
    use parquet::basic::{ConvertedType, Repetition, Type as Physical};
    use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::types::Type;
    use std::sync::Arc;
    let err = |source: parquet::errors::ParquetError| OutputError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let io = |source: std::io::Error| OutputError::ParquetIo {
        path: path.to_path_buf(),
        source,
    };
    let fields: Vec<Arc<Type>> = names
        .iter()
        .zip(columns)
        .map(|(name, c)| {
            let b = match c {
                ParquetColumn::Double(_) => Type::primitive_type_builder(name, Physical::DOUBLE)
                    .with_repetition(Repetition::REQUIRED),
                ParquetColumn::OptionalDouble(_) => {
                    Type::primitive_type_builder(name, Physical::DOUBLE)
                        .with_repetition(Repetition::OPTIONAL)
                }
                ParquetColumn::OptionalText(_) => {
                    Type::primitive_type_builder(name, Physical::BYTE_ARRAY)
                        .with_converted_type(ConvertedType::UTF8)
                        .with_repetition(Repetition::OPTIONAL)
                }
            };
            b.build().map(Arc::new)
        })
        .collect::<Result<_, _>>()
        .map_err(err)?;
    let schema = Arc::new(
        Type::group_type_builder(schema)
            .with_fields(fields)
            .build()
            .map_err(err)?,
    );
    let tmp = temp_path(path);
    let file = std::fs::File::create(&tmp).map_err(io)?;
    let mut w =
        SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))
            .map_err(err)?;
    let mut rg = w.next_row_group().map_err(err)?;
    for c in columns {
        let mut col = rg.next_column().map_err(err)?.ok_or_else(|| {
            err(parquet::errors::ParquetError::General(
                "the writer has fewer columns than the table".into(),
            ))
        })?;
        match c {
            ParquetColumn::Double(v) => {
                col.typed::<DoubleType>()
                    .write_batch(v, None, None)
                    .map_err(err)?;
            }
            ParquetColumn::OptionalDouble(v) => {
                let def: Vec<i16> = v.iter().map(|x| x.is_some() as i16).collect();
                let vals: Vec<f64> = v.iter().flatten().copied().collect();
                col.typed::<DoubleType>()
                    .write_batch(&vals, Some(&def), None)
                    .map_err(err)?;
            }
            ParquetColumn::OptionalText(v) => {
                let def: Vec<i16> = v.iter().map(|x| x.is_some() as i16).collect();
                let vals: Vec<ByteArray> = v
                    .iter()
                    .flatten()
                    .map(|s| ByteArray::from(s.as_str()))
                    .collect();
                col.typed::<ByteArrayType>()
                    .write_batch(&vals, Some(&def), None)
                    .map_err(err)?;
            }
        }
        col.close().map_err(err)?;
    }
    rg.close().map_err(err)?;
    w.close().map_err(err)?;
    std::fs::rename(&tmp, path).map_err(io)
}
