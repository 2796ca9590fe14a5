use super::boxplot::quantile;
use super::*;
use quick_xml::events::Event;

/// Every element of `svg` with its attributes, after checking that the document is
/// well-formed XML with exactly one root element, `<svg>`.
fn elements(svg: &str) -> Vec<(String, Vec<(String, String)>)> {
    let mut reader = quick_xml::Reader::from_str(svg);
    let (mut depth, mut roots, mut out) = (0usize, Vec::new(), Vec::new());
    loop {
        let event = reader.read_event().expect("well-formed XML");
        let (e, opens) = match &event {
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(_) => {
                depth -= 1;
                continue;
            }
            Event::Text(t) => {
                assert!(depth > 0 || t.trim().is_empty(), "text outside the root");
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = e.name().as_ref().to_string();
        if depth == 0 {
            roots.push(name.clone());
        }
        let attrs = e.attributes().map(|a| {
            let a = a.expect("well-formed attribute");
            let key = a.key.as_ref().to_string();
            (
                key,
                a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .unwrap()
                    .into_owned(),
            )
        });
        out.push((name, attrs.collect()));
        depth += usize::from(opens);
    }
    assert_eq!(depth, 0, "unclosed elements");
    assert_eq!(roots, ["svg"]);
    out
}

fn attr<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

fn num(attrs: &[(String, String)], key: &str) -> i32 {
    attr(attrs, key).unwrap().parse().unwrap()
}

/// Every pixel point drawn in `colour` (as plotters writes it, e.g. "#010203"): polyline
/// vertices and rectangle and circle corners.
fn drawn_in(svg: &str, colour: &str) -> Vec<(i32, i32)> {
    let mut points = Vec::new();
    for (name, a) in elements(svg) {
        let ink = [attr(&a, "stroke"), attr(&a, "fill")];
        if !ink.contains(&Some(colour)) {
            continue;
        }
        match name.as_str() {
            "polyline" => {
                for xy in attr(&a, "points").unwrap().split_whitespace() {
                    let (x, y) = xy.split_once(',').unwrap();
                    points.push((x.parse().unwrap(), y.parse().unwrap()));
                }
            }
            "rect" => {
                let (x, y) = (num(&a, "x"), num(&a, "y"));
                points.push((x, y));
                points.push((x + num(&a, "width"), y + num(&a, "height")));
            }
            "circle" => points.push((num(&a, "cx"), num(&a, "cy"))),
            _ => {}
        }
    }
    points
}

fn assert_inside(points: &[(i32, i32)], ((left, top), (right, bottom)): Corners) {
    assert!(!points.is_empty(), "nothing drawn");
    for &(x, y) in points {
        assert!(
            (left..=right).contains(&x) && (top..=bottom).contains(&y),
            "({x}, {y}) outside"
        );
    }
}

fn assert_clean(svg: &str) {
    elements(svg);
    assert!(
        !svg.contains("NaN") && !svg.to_lowercase().contains("inf"),
        "{svg}"
    );
}

const INK: Rgb = Rgb(1, 2, 3);
const INK_SVG: &str = "#010203";

fn busy_line_chart() -> LineChart {
    let wild = vec![
        (-5.0, 0.5),
        (5.0, 3.0),
        (15.0, -2.0),
        (5.0, 0.5),
        (20.0, 20.0),
        (2.0, 0.2),
    ];
    LineChart::new("wild data")
        .x_label("x [m]")
        .y_label("y [m/s²]")
        .x_range(0.0, 10.0)
        .y_range(0.0, 1.0)
        .series(
            Series::new("a", wild.clone())
                .style(SeriesStyle::LineMarkers)
                .colour(INK),
        )
        .series(
            Series::new("b", wild.clone())
                .style(SeriesStyle::StepPost)
                .colour(INK),
        )
        .series(Series::new("c", wild).dashed(true).colour(INK))
        .band(Band::new(-10.0, 0.5, "band").colour(INK))
        .hline(RefLine::new(5.0, "out of range"))
        .vline(RefLine::new(3.0, "in range").dashed(true))
        .legend(LegendPosition::Hidden) // its keys share the data's colour
}

#[test]
fn line_data_outside_the_ranges_stays_inside_the_frame() {
    let (svg, corners) = busy_line_chart().render();
    assert_inside(&drawn_in(&svg, INK_SVG), corners);
    assert!(
        !svg.contains("out of range"),
        "a reference line outside the range is dropped"
    );
    assert!(svg.contains("in range"));
}

#[test]
fn bars_beyond_the_range_are_cut_at_the_frame() {
    let (svg, corners) = BarChart::new("bars")
        .categories(["a", "b", "c"])
        .group(BarGroup::new("g", vec![0.5, 3.0, -2.0]))
        .ranges("r", vec![Some((0.2, 0.8)), Some((-1.0, 5.0)), None])
        .y_range(0.0, 1.0)
        .legend(LegendPosition::Hidden)
        .render();
    assert_inside(&drawn_in(&svg, "#0072B2"), corners);
    assert_inside(&drawn_in(&svg, "#222222"), corners);
}

#[test]
fn non_finite_input_never_reaches_the_output() {
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let pts = vec![
        (0.0, 1.0),
        (1.0, f64::NAN),
        (2.0, 2.0),
        (f64::INFINITY, 3.0),
        (3.0, 1.5),
    ];
    let line = LineChart::new("line\u{1}with a control character")
        .series(Series::new("s", pts.clone()).style(SeriesStyle::LineMarkers))
        .series(Series::new("step", pts).style(SeriesStyle::StepPost))
        .band(Band::new(f64::NAN, 1.0, "dropped band"))
        .hline(RefLine::new(f64::INFINITY, "dropped line"));
    let long: Vec<P> = (0..3 * MAX_POINTS_PER_SERIES)
        .map(|i| {
            (
                i as f64,
                if i % 1000 == 7 {
                    f64::NAN
                } else {
                    (i as f64).sin()
                },
            )
        })
        .collect();
    let history = LineChart::new("history").series(Series::new("s", long));
    let bars = BarChart::new("bars")
        .categories(["a", "b"])
        .group(BarGroup::new("g", vec![1.0, f64::NAN]))
        .ranges("r", vec![Some((f64::NAN, 1.0)), Some((0.5, f64::INFINITY))]);
    let boxes = BoxChart::new("boxes")
        .category("a", vec![1.0, 2.0, f64::NAN, 3.0, f64::INFINITY])
        .category("b", bad.to_vec())
        .points(true)
        .band(Band::new(f64::NEG_INFINITY, 2.0, "band"));
    let heat = Heatmap::new("heat")
        .rows(["a", "b"])
        .columns(["a", "b"])
        .values(vec![vec![1.0, f64::NAN], vec![f64::INFINITY, 0.5]]);
    for svg in [
        line.to_svg(),
        history.to_svg(),
        bars.to_svg(),
        boxes.to_svg(),
        heat.to_svg(),
    ] {
        assert_clean(&svg);
    }
}

#[test]
fn a_chart_without_finite_data_is_a_valid_svg_saying_so() {
    let nan = vec![(f64::NAN, f64::NAN); 3];
    let charts = [
        LineChart::new("empty").to_svg(),
        LineChart::new("nan").series(Series::new("s", nan)).to_svg(),
        BarChart::new("empty").to_svg(),
        BoxChart::new("nan").category("a", vec![f64::NAN]).to_svg(),
        Heatmap::new("empty").to_svg(),
    ];
    for svg in charts {
        assert_clean(&svg);
        assert!(svg.contains("no data"));
    }
}

#[test]
fn same_input_same_bytes() {
    let boxes = || {
        let v: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.37).sin()).collect();
        BoxChart::new("b")
            .category("a", v.clone())
            .category("b", v)
            .points(true)
            .to_svg()
    };
    assert_eq!(busy_line_chart().to_svg(), busy_line_chart().to_svg());
    assert_eq!(boxes(), boxes());
    assert_ne!(
        busy_line_chart().to_svg(),
        busy_line_chart().y_range(0.0, 2.0).to_svg()
    );
}

#[test]
fn decimation_keeps_each_buckets_min_and_max_in_order() {
    let pts: Vec<P> = (0..10_000)
        .map(|i| (i as f64, (i as f64 * 0.37).sin() * (1.0 + (i % 97) as f64)))
        .collect();
    let out = decimate_min_max(&pts, 100);
    assert!(out.len() <= 200);
    assert!(out.windows(2).all(|w| w[0].0 < w[1].0), "order kept");
    for run in pts.chunks(100) {
        let lo = run.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        let hi = run.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!(out.contains(lo) && out.contains(hi));
    }
    assert_eq!(decimate_min_max(&pts[..150], 100), pts[..150].to_vec());
}

#[test]
fn whiskers_are_the_5th_and_95th_percentiles() {
    let sorted: Vec<f64> = (0..=100).map(f64::from).collect();
    assert_eq!(quantile(&sorted, 0.05), 5.0);
    assert_eq!(quantile(&sorted, 0.95), 95.0);
    assert_eq!(quantile(&[2.0, 4.0], 0.5), 3.0);
}

#[test]
fn clipping_splits_a_line_where_it_leaves_the_frame() {
    let b = Bounds {
        x: (0.0, 10.0),
        y: (0.0, 1.0),
    };
    let pieces = b.clip_polyline(&[(1.0, 0.5), (3.0, 1.5), (5.0, 0.5), (6.0, 0.5)]);
    assert_eq!(
        pieces,
        [
            vec![(1.0, 0.5), (2.0, 1.0)],
            vec![(4.0, 1.0), (5.0, 0.5), (6.0, 0.5)]
        ]
    );
    assert!(b.clip_polyline(&[(-1.0, 2.0), (11.0, 2.0)]).is_empty());
}

#[test]
fn long_legend_labels_wrap_to_two_lines() {
    assert_eq!(wrap("a bb ccc", 4), ["a bb", "ccc"]);
    assert_eq!(wrap("aaaa bbbb cccc", 4), ["aaaa", "bbbb…"]);
}
