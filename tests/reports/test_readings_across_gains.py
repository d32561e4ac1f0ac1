"""The readings evidence against the LPC's gain K (issue 23): the verdict is computed from the
closeness numbers it prints (fed altered numbers here); and the tricycle form against K_gamma."""

from orchestrator.reports.paper import gains as P

C = ("axle-tangent", "guidance", 0.08)  # the default reading
A = ("axle-zero", "tracking", 0.08)


def test_the_default_closest_at_every_k_does_not_depend_on_it():
    dep = {0.5: {C: 0.8, A: 0.9}, 1.5: {C: 0.4, A: 0.6}}
    text = P.k_verdict(dep, C)
    assert text.startswith("The default reading (C/guidance/a=0.08) is the closest at K = 0.5, 1.5.")
    assert "ranges 0.400-0.800" in text and text.endswith("does not depend on the unpublished K.")


def test_another_reading_closer_at_some_k_is_named_with_its_numbers():
    dep = {1.0: {C: 0.5, A: 0.3}, 1.5: {C: 0.4, A: 0.6}}
    text = P.k_verdict(dep, C)
    assert "closest at K = 1.5; at K = 1 A/tracking/a=0.08 is closer (0.300 against 0.500)" in text
    assert text.endswith("depends on the unpublished K.")
    assert P.k_verdict({1.0: {C: 0.5, A: 0.3}}, C).startswith("The default reading (C/guidance/a=0.08) "
                                                            "is the closest at no K tried")


def test_the_section_ranks_the_default_at_each_k():
    dep = {1.0: {C: 0.5, A: 0.3}, 1.5: {C: 0.4, A: 0.6}}
    lines = P._k_section(dep, C, 3)
    assert "closeness of the 12 LPC cells" in lines[2]
    assert "| 1 | A axle-zero/tracking/a=0.08 | 0.3 | 0.5 | 2 of 2 |" in lines
    assert "| 1.5 | C axle-tangent/guidance/a=0.08 | 0.4 | 0.4 | 1 of 2 |" in lines


def test_the_kgamma_verdict_measures_the_spread_and_names_lost_gains():
    table = {"ellipse": {3.0: 3.0, 30.0: 0.25, 1000.0: 0.06}, "lemniscate": {3.0: 0.1, 30.0: 0.09}}
    text = P.kgamma_verdict(table)
    assert text.startswith("ellipse: 0.06 cm at K_gamma = 1000 to 3 cm at 3 (x50, depends)")
    assert "lemniscate: 0.09 cm at K_gamma = 30 to 0.1 cm at 3 (x1.11, hardly depends)" in text
    lost = P.kgamma_verdict({"circle": {3.0: None, 30.0: 0.2}})
    assert lost == "circle: 0.2 cm at K_gamma = 30 to 0.2 cm at 30 (x1, depends), lost at K_gamma = 3"
    assert P.kgamma_verdict({"circle": {3.0: None}}) == "circle: lost at every K_gamma"
