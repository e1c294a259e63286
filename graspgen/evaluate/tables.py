"""Markdown tables of an evaluation's results (``results.md``; also what ``graspgen evaluate`` prints)."""

from __future__ import annotations

__all__ = ["GRASP_COLUMNS", "MOTION_COLUMNS", "markdown_table", "render_markdown"]

# (key in the row dict, header, format)
GRASP_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("method", "method", "{}"),
    ("object", "object", "{}"),
    ("apd", "APD (m) ↑", "{:.3f}"),
    ("contact_ratio_pct", "contact (%) ↑", "{:.1f}"),
    ("penetration_cm", "interpenetration (cm) ↓", "{:.2f}"),
    ("penetration_mean_cm", "mean depth (cm)", "{:.3f}"),
    ("penetration_max_cm", "max depth (cm)", "{:.2f}"),
    ("surface_contact_pct", "hand skin contact (%) ↑", "{:.1f}"),
    ("surface_penetration_cm", "hand skin interpenetration (cm) ↓", "{:.2f}"),
    ("surface_max_depth_cm", "hand skin max depth (cm)", "{:.2f}"),
    ("conditions", "conditions", "{}"),
    ("samples", "samples", "{}"),
)
MOTION_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("method", "method", "{}"),
    ("ade_markers_m", "ADE markers (m) ↓", "{:.3f}"),
    ("ade_joints_m", "ADE joints (m) ↓", "{:.3f}"),
    ("skating_heels", "skating heels ↓", "{:.3f}"),
    ("heel_contact_pct", "heel on floor (%)", "{:.0f}"),
    ("median_heel_speed", "median heel speed (m/s) ↓", "{:.3f}"),
    ("steps_per_clip", "steps / clip", "{:.2f}"),
    ("skating_foot_joints", "skating foot joints ↓", "{:.3f}"),
    ("pskl_j_pred_to_gt", "PSKL-J pred→GT ↓", "{:.3f}"),
    ("pskl_j_gt_to_pred", "PSKL-J GT→pred ↓", "{:.3f}"),
    ("foot_height_cm", "foot height (cm)", "{:.1f}"),
    ("floating_pct", "floating (%) ↓", "{:.1f}"),
    ("sinking_pct", "sinking (%) ↓", "{:.1f}"),
    ("body_penetration_cm", "body in object (cm) ↓", "{:.2f}"),
    ("body_markers_inside", "body markers inside ↓", "{:.2f}"),
    ("bone_length_std_cm", "bone-length std (cm) ↓", "{:.2f}"),
    ("bone_length_max_dev_pct", "bone-length max dev. (%) ↓", "{:.1f}"),
    ("ade_protocol", "ADE of", "{}"),
    ("clips", "clips", "{}"),
    ("samples_per_clip", "samples/clip", "{}"),
)


def markdown_table(rows: list[dict], columns: tuple[tuple[str, str, str], ...]) -> str:
    """A GitHub-markdown table; ``None`` values print as ``—`` (metric not applicable)."""
    lines = ["| " + " | ".join(h for _, h, _ in columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    for r in rows:
        cells = ["—" if r.get(k) is None else fmt.format(r[k]) for k, _, fmt in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _protocol_note(motion: dict) -> str:
    k = motion.get("num_samples", 1)
    return (
        "ADE protocol (column `ADE of`): `single deterministic output` rows are scored on their one motion per clip; "
        + (
            f"the pipeline rows draw K = {k} samples per clip and report the **minimum** ADE over them "
            "(SAGA's best-of-10 protocol), "
            "while their skating, PSKL-J and plausibility columns are over all K motions. "
            if k > 1 or motion.get("pipeline_clips")
            else ""
        )
        + "Only rows with the same protocol compare like with like."
    )


def _grasp_protocol(grasp: dict) -> list[str]:
    """The grasp table's protocol: where its condition comes from, what chose the checkpoint,
    the post-processing of each row, and the surfaces and thresholds of its contact columns."""
    mm = grasp.get("contact_threshold_m", 0.003) * 1000
    surface = grasp.get("hand_surface")
    return [
        "Protocol:",
        f"- frame: {grasp.get('frame', 'object')}; condition: the object alone, turned by "
        f"{grasp.get('frame_source', 'its world orientation')} (a user's run turns it towards the start pose).",
        "- splits: test = held-out objects; the VAE trained on `train` and its checkpoint was chosen on `val` "
        "(neither holds a test object, nor a grasp by a test subject: those are `holdout`).",
        "- post-processing: `GraspPoseVAE` = the decoder's markers as sampled; `+ refinement` = each sample posed on "
        "the procedural body of its own regressed proportions and refined against the object "
        "(`graspgen.refine.refine_grasps`, as `generate` does); the ground truth as recorded.",
        f"- contact surfaces: {grasp['hand_points']} for every row; "
        + (f"hand skin columns: {surface}, only where a row's grasps are bodies. " if surface else "")
        + f"Contact: |signed distance| < {mm:g} mm (SAGA's logs count 1 mm); interpenetration: sum over the "
        "points of their depth inside the object mesh, mean over samples (a sum: it grows with the number of points, "
        "so marker and skin columns are not on one scale).",
    ]


def _motion_protocol(motion: dict) -> list[str]:
    """The motion table's protocol (frame, splits, post-processing, thresholds)."""
    pc = motion.get("pipeline_clips") or {}
    splits = ", ".join(pc.get("vae_train_splits", ["train", "val"]))
    return [
        "Protocol:",
        "- frame: each clip in its canonical frame (frame-0 pelvis at the origin, facing +y); end poses as above.",
        "- splits: test clips by subject; TemporalInfilling and LiftUp trained on `train`, checkpoints chosen on "
        f"`val`; the pipeline rows leave out every clip whose end grasp is in a grasp-pose split the VAE has seen "
        f"({splits}).",
        "- post-processing: the pipeline rows and their linear-interpolation baseline get the same blends into the "
        "start pose and the grasp; on the body path both are carried by the procedural body the same way "
        "(footsteps, leg IK).",
        "- thresholds: skating within 5 cm of the floor and faster than 75 mm/s; heel on floor within 5 cm; foot "
        "joints measured above their planted height in the clip.",
    ]


def _plausibility_note(motion: dict) -> str:
    t = motion.get("thresholds")
    if not t:
        return ""
    return (
        f"Plausibility over the motion (docs/metrics.md): foot height = mean over frames of the lowest of the "
        f"{motion.get('foot_points', 'foot points')} (floor at 0; the ground-truth row is the reference); "
        f"floating / sinking = % of frames with it above {t['floating_m'] * 100:g} cm / "
        f"below {t['sinking_m'] * 100:g} cm; body in object = summed depth of the "
        f"{motion.get('body_points', 'non-hand markers')} inside the object mesh, mean over all frames, and "
        f"body markers inside = their mean count deeper than {t['inside_margin_m'] * 1000:g} mm; "
        "bone-length std = std over frames of each of the 21 bones' length, mean over bones; "
        "bone-length max dev. = largest change of a bone from the first frame, relative to the bone "
        f"(bones under {t['short_bone_m'] * 100:g} cm: to {t['short_bone_m'] * 100:g} cm), mean over motions."
    )


def _contact_note() -> str:
    return (
        "Heel contact (docs/metrics.md): heel on floor = % of frames with a heel marker within 5 cm of the floor; "
        "median heel speed over all frames and both heels; steps / clip = swings of the heels (a swing: at least "
        "3 frames not planted between two planted frames, planted = within 5 cm of the floor and slower than "
        "0.22 m/s), the stride measure. Low skating only counts beside heels on the floor that are still."
    )


def _plausibility_summary(plaus: dict, label: str) -> str:
    fails = ", ".join(f"{name} {frac:.0%}" for name, frac in plaus["fail"].items()) or "none"
    return (
        f"{label}: over {plaus['samples']} generated motions, against the training data's body (docs/metrics.md): "
        f"largest bone-length deviation {plaus['mean_bone_length_error']:.1%} (mean over samples), shoulder width "
        f"{plaus['mean_shoulder_width_error']:.1%}; "
        f"lowest foot marker {plaus['mean_foot_height_start'] * 100:.1f} cm at the "
        f"start, {plaus['mean_foot_height_end'] * 100:.1f} cm at the grasp; peak pelvis speed "
        f"{plaus['mean_peak_pelvis_speed']:.2f} m/s; heel skating {plaus.get('mean_heel_skating', 0):.3f}; "
        f"final right hand–object distance {plaus['mean_final_hand_distance'] * 100:.1f} cm, deepest right-hand "
        f"marker {plaus.get('mean_hand_depth', 0) * 100:.2f} cm inside; non-hand markers inside the object "
        f"{plaus['mean_body_markers_inside']:.2f}. Samples failing a check: {plaus['fail_any']:.0%} ({fails})."
    )


def render_markdown(results: dict) -> str:
    """``results.md``: a header with the run's inputs, then the grasp-pose and motion tables
    (each replaced by a one-line note when its stage was left out)."""
    s = results["settings"]
    ck = results["checkpoints"]
    out = [
        "# graspgen evaluation",
        "",
        f"data `{results['data']}` · seed {s['seed']} · K = {s['num_samples']} samples · device {s['device']}"
        + (f" · first {s['limit']} test items per table" if s.get("limit") else ""),
        "",
        f"checkpoints: pose `{ck['pose']}` · infill `{ck['infill']}` · liftup `{ck['liftup']}`",
        "",
        "## Grasp pose",
        "",
    ]
    grasp = results.get("grasp_pose")
    if grasp is None:
        out.append(f"skipped: {results['skipped'].get('grasp_pose', 'no pose stage')}")
    else:
        out += [
            f"Test split of the grasp_pose cache; K = {grasp['num_samples']} samples per condition; contact and "
            f"interpenetration on the {grasp['hand_points']} against the object mesh "
            f"(contact: |signed distance| < {grasp.get('contact_threshold_m', 0.003) * 1000:g} mm; "
            "interpenetration: sum over hand points of the depth inside, mean over samples). "
            "`ground truth` = the recorded grasps (APD needs K samples of one condition: —).",
            "",
            *_grasp_protocol(grasp),
            "",
            markdown_table(grasp["rows"], GRASP_COLUMNS),
        ]
    out += ["", "## Motion", ""]
    motion = results.get("motion")
    if motion is None:
        out.append(f"skipped: {results['skipped'].get('motion', 'no infilling stage')}")
    else:
        note = results["skipped"].get("motion_markers")
        out += [
            f"{motion['num_clips']} test clips of {motion['num_frames']} frames at {motion['fps']:g} fps; "
            f"end poses: {motion['end_pose']}. Skating: fraction of (motion, step, foot) within 5 cm of the floor "
            "moving faster than 75 mm/s. PSKL-J on joint accelerations. — = not applicable "
            "(trivially 0 for the ground truth, or no LiftUp)." + (f" {note}." if note else ""),
            "",
            *_motion_protocol(motion),
            "",
            _protocol_note(motion),
            "",
            _plausibility_note(motion),
            "",
            _contact_note(),
            "",
        ]
        paths = (
            ("markers", "### Marker path (the paper's protocol)",
             "LiftUp's markers; the pipeline with `body=\"markers\"`."),
            ("body", "### Body path (what `generate` returns)",
             "The same motions carried by one procedural body from start to grasp: its shape fitted to the start pose, "
             "footsteps planned and planted, the legs by IK; the pipeline with `body=\"procedural\"` (the default), "
             "whose grasps are refined on that body before the ranking. Baselines get the same post-processing."),
        )  # fmt: skip
        for path, title, text in paths:
            group = [r for r in motion["rows"] if r.get("path", "markers") in (path, "both")]
            if path == "body" and len(group) <= 1:
                continue
            out += [title, "", text, "", markdown_table(group, MOTION_COLUMNS), ""]
        pc = motion.get("pipeline_clips")
        if pc:
            splits = ", ".join(pc["vae_train_splits"])
            out += [
                "",
                f"pipeline rows: {pc['used']} of {pc['test_clips']} test clips; "
                f"{pc['excluded']} excluded because their end grasp "
                f"is in a split the VAE has seen in training or checkpoint selection ({splits})"
                + (f": {', '.join(pc['excluded_clips'])}" if pc["excluded_clips"] else "")
                + ".",
            ]
    plaus = (motion or {}).get("plausibility")
    if plaus:
        if "samples" in plaus:  # results of an earlier version: one summary, the marker path
            plaus = {"markers": plaus}
        out += ["", "### Plausibility of the pipeline's samples", ""]
        for path, label in (("procedural", "Body path (default)"), ("markers", "Marker path")):
            if plaus.get(path):
                out += [_plausibility_summary(plaus[path], label), ""]
    if results.get("regressor"):
        out += ["", f"marker→joint regressor (pipeline rows): {results['regressor']}"]
    return "\n".join(out) + "\n"
