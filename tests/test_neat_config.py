"""Config loading: the published INI unchanged, neat-python parity, broken files, overrides."""

import re
from pathlib import Path

import pytest

from prosky.neat import Config, ConfigError
from prosky.neat.sections import EXTENSION_KEYS

REPO = Path(__file__).resolve().parents[1]
PACKAGED = REPO / "prosky" / "data" / "prosky-published.ini"
SHARED = REPO.parent / "shared" / "reference" / "prosky-published.ini"
#: The published file itself where the checkout has shared/ beside it, else the packaged copy.
PUBLISHED = SHARED if SHARED.is_file() else PACKAGED
XOR = Path(__file__).parent / "data" / "xor.ini"


@pytest.mark.skipif(not SHARED.is_file(), reason="no ../shared/reference beside this checkout")
def test_packaged_copy_is_the_published_file_byte_for_byte():
    assert PACKAGED.read_bytes() == SHARED.read_bytes()


def _published_text() -> str:
    return PUBLISHED.read_text()


def _load_text(tmp_path, text: str) -> Config:
    p = tmp_path / "broken.ini"
    p.write_text(text)
    return Config.from_ini(p)


@pytest.fixture(scope="module")
def published() -> Config:
    return Config.from_ini(PUBLISHED)


def test_published_file_loads_unchanged(published):
    c = published
    assert c.neat.pop_size == 50 and c.neat.fitness_criterion == "max"
    assert c.neat.fitness_threshold == 495.0 and c.neat.no_fitness_termination is True
    assert c.genome.num_inputs == 11 and c.genome.num_outputs == 32
    assert c.genome.input_keys == [-i for i in range(1, 12)]
    assert c.genome.output_keys == list(range(32))
    assert c.genome.activation_options == ("identity", "relu")
    assert c.genome.aggregation_options == ("sum",)
    assert c.genome.feed_forward is True and c.genome.initial_connection == "full_direct"
    assert c.species_set.compatibility_threshold == 3.0
    assert c.stagnation.species_fitness_func == "max" and c.stagnation.max_stagnation == 1000
    assert c.stagnation.species_elitism == 0  # neat-python default
    assert c.reproduction.elitism == 2 and c.reproduction.survival_threshold == 0.2
    assert c.reproduction.min_species_size == 1  # neat-python default


@pytest.mark.parametrize("path", [PUBLISHED, XOR])
def test_values_match_neat_python_parse(path):
    neat = pytest.importorskip("neat")
    theirs = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                         neat.DefaultStagnation, str(path))
    ours = Config.from_ini(path)
    pairs = [(ours.neat, theirs), (ours.genome, theirs.genome_config),
             (ours.species_set, theirs.species_set_config), (ours.stagnation, theirs.stagnation_config),
             (ours.reproduction, theirs.reproduction_config)]
    for section, other in pairs:
        for name, value in vars(section).items():
            if name in ("attrs", "input_key_tuple", "output_key_tuple", "connection_type",
                        "connection_fraction", "surer", "initial_connection", "structural_mutation_surer",
                        "single_structural_mutation", *EXTENSION_KEYS):  # (prosky's own keys)
                continue
            expected = getattr(other, name)
            if isinstance(value, tuple):
                expected = tuple(expected)
            if name.endswith("_default") and isinstance(expected, str):
                assert value.lower() == expected.lower(), name
                continue
            assert value == expected, name
    assert ours.genome.connection_type == theirs.genome_config.initial_connection
    assert ours.genome.input_keys == theirs.genome_config.input_keys


def test_omitted_single_structural_mutation_is_false_unlike_neat_python_2():
    """neat-python 2.0.0 returns the raw default string 'false' (truthy) when the key is omitted,
    so it silently runs single-structural-mutation mode; we read the documented default, False."""
    neat = pytest.importorskip("neat")
    theirs = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                         neat.DefaultStagnation, str(PUBLISHED))
    assert theirs.genome_config.single_structural_mutation == "false"  # the quirk
    assert Config.from_ini(PUBLISHED).genome.single_structural_mutation is False


def test_round_trip_and_neat_python_reads_our_ini(tmp_path, published):
    again = Config.from_string(published.to_ini_string())
    assert again == published
    out = tmp_path / "written.ini"
    published.save_ini(out)
    neat = pytest.importorskip("neat")
    theirs = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                         neat.DefaultStagnation, str(out))
    assert theirs.pop_size == 50 and theirs.genome_config.num_outputs == 32


def _edit(text: str, key: str, line: str | None) -> str:
    """Replace (or delete, line=None) the line that sets ``key``."""
    pattern = re.compile(rf"^{key}\s*=.*$", re.M)
    assert pattern.search(text), key
    return pattern.sub("" if line is None else line, text, count=1)


BROKEN = [
    # (description, transform, section, key, words in the rule)
    ("unknown genome key",
     lambda t: t.replace("[DefaultGenome]\n", "[DefaultGenome]\nconn_add_probb = 0.1\n"),
     "DefaultGenome", "conn_add_probb", "unknown key"),
    ("unknown NEAT key", lambda t: t.replace("[NEAT]\n", "[NEAT]\npopsize = 3\n"),
     "NEAT", "popsize", "unknown key"),
    ("unknown stagnation key", lambda t: t.replace("max_stagnation", "max_stagnations"),
     "DefaultStagnation", "max_stagnations", "unknown key"),
    ("missing pop_size", lambda t: _edit(t, "pop_size", None), "NEAT", "pop_size", "missing required key"),
    ("missing weight_mutate_rate", lambda t: _edit(t, "weight_mutate_rate", None),
     "DefaultGenome", "weight_mutate_rate", "missing required key"),
    ("missing compatibility_threshold", lambda t: _edit(t, "compatibility_threshold", None),
     "DefaultSpeciesSet", "compatibility_threshold", "missing required key"),
    ("pop_size not int", lambda t: _edit(t, "pop_size", "pop_size = many"), "NEAT", "pop_size", "integer"),
    ("pop_size zero", lambda t: _edit(t, "pop_size", "pop_size = 0"), "NEAT", "pop_size", ">= 1"),
    ("probability > 1", lambda t: _edit(t, "conn_add_prob", "conn_add_prob = 1.5"),
     "DefaultGenome", "conn_add_prob", "[0, 1]"),
    ("bool word", lambda t: _edit(t, "feed_forward", "feed_forward = maybe"),
     "DefaultGenome", "feed_forward", "boolean"),
    ("float word", lambda t: _edit(t, "bias_mutate_power", "bias_mutate_power = strong"),
     "DefaultGenome", "bias_mutate_power", "number"),
    ("unknown activation", lambda t: _edit(t, "activation_options", "activation_options = identity swish"),
     "DefaultGenome", "activation_options", "registered"),
    ("default not in options", lambda t: _edit(t, "activation_default", "activation_default = sigmoid"),
     "DefaultGenome", "activation_default", "activation_options"),
    ("min above max", lambda t: _edit(t, "weight_min_value", "weight_min_value = 31"),
     "DefaultGenome", "weight_max_value", "weight_min_value"),
    ("criterion", lambda t: _edit(t, "fitness_criterion", "fitness_criterion = best"),
     "NEAT", "fitness_criterion", "max, min, mean"),
    ("species fitness func", lambda t: _edit(t, "species_fitness_func", "species_fitness_func = top"),
     "DefaultStagnation", "species_fitness_func", "must be one of"),
    ("connectivity", lambda t: _edit(t, "initial_connection", "initial_connection = everything"),
     "DefaultGenome", "initial_connection", "must be one of"),
    ("partial without fraction",
     lambda t: _edit(t, "initial_connection", "initial_connection = partial_direct"),
     "DefaultGenome", "initial_connection", "fraction"),
    ("survival threshold", lambda t: _edit(t, "survival_threshold", "survival_threshold = 0"),
     "DefaultReproduction", "survival_threshold", "(0, 1]"),
    ("duplicate key", lambda t: t.replace("[DefaultReproduction]\n", "[DefaultReproduction]\nelitism = 1\n"),
     "DefaultReproduction", "elitism", "twice"),
    ("infinite init mean, infinite bound",
     lambda t: _edit(_edit(t, "weight_init_mean", "weight_init_mean = inf"), "weight_max_value",
                     "weight_max_value = inf"),
     "DefaultGenome", "weight_init_mean", "finite where weight_min_value or weight_max_value is infinite"),
    ("infinite init stdev, infinite bound",
     lambda t: _edit(_edit(t, "bias_init_stdev", "bias_init_stdev = inf"), "bias_min_value",
                     "bias_min_value = -inf"),
     "DefaultGenome", "bias_init_stdev", "finite"),
    ("infinite mutate power, infinite bound",
     lambda t: _edit(_edit(t, "response_mutate_power", "response_mutate_power = inf"), "response_max_value",
                     "response_max_value = inf"),
     "DefaultGenome", "response_mutate_power", "finite"),
    ("infinite init mean and stdev", lambda t: _edit(_edit(t, "weight_init_mean", "weight_init_mean = inf"),
                                                      "weight_init_stdev", "weight_init_stdev = inf"),
     "DefaultGenome", "weight_init_stdev", "finite where weight_init_mean is infinite"),
    ("uniform init, infinite mean", lambda t: _edit(t, "bias_init_mean",
                                                     "bias_init_mean = -inf\nbias_init_type = uniform"),
     "DefaultGenome", "bias_init_mean", "must leave a finite interval under bias_init_type = uniform: "
     "max(bias_min_value, mean - 2 stdev) to min(bias_max_value, mean + 2 stdev) is [-30.0, -inf]"),
    ("uniform init, finite ends, infinite width",
     lambda t: _edit(_edit(_edit(t, "weight_init_stdev",
                                 "weight_init_stdev = inf\nweight_init_type = uniform"),
                           "weight_min_value", "weight_min_value = -1e308"),
                     "weight_max_value", "weight_max_value = 1e308"),
     "DefaultGenome", "weight_init_mean", "is [-1e+308, 1e+308], whose ends or width are not finite"),
    ("seed out of range", lambda t: t.replace("[NEAT]\n", "[NEAT]\nseed = -1\n"), "NEAT", "seed",
     "[0, 2^63 - 1]"),
    ("seed past 64 bits", lambda t: t.replace("[NEAT]\n", f"[NEAT]\nseed = {2**63}\n"), "NEAT", "seed",
     "[0, 2^63 - 1]"),
    ("disable prob > 1",
     lambda t: t.replace("[DefaultGenome]\n", "[DefaultGenome]\nenabled_crossover_disable_prob = 2\n"),
     "DefaultGenome", "enabled_crossover_disable_prob", "[0, 1]"),
]


@pytest.mark.parametrize("desc,transform,section,key,rule", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_files_name_section_key_and_rule(tmp_path, desc, transform, section, key, rule):
    with pytest.raises(ConfigError) as info:
        _load_text(tmp_path, transform(_published_text()))
    msg = str(info.value)
    assert f"[{section}]" in msg and key in msg and rule in msg, msg
    assert info.value.section == section and info.value.key == key


def test_missing_and_unknown_sections(tmp_path):
    text = _published_text()
    no_stag = re.sub(r"\[DefaultStagnation\][^\[]*", "", text)
    with pytest.raises(ConfigError, match=r"\[DefaultStagnation\]: missing required section"):
        _load_text(tmp_path, no_stag)
    with pytest.raises(ConfigError, match=r"\[DefaultGenomes\]: unknown section"):
        _load_text(tmp_path, text + "\n[DefaultGenomes]\nx = 1\n")
    with pytest.raises(FileNotFoundError):
        Config.from_ini(tmp_path / "nope.ini")


def test_an_infinite_init_mean_within_finite_bounds_is_clamped_as_in_neat_python(tmp_path):
    """neat-python accepts weight_init_mean = inf and clamps every new weight to weight_max_value."""
    from prosky.neat import Population

    cfg = _load_text(tmp_path, _edit(_published_text(), "weight_init_mean", "weight_init_mean = inf"))
    genome = next(iter(Population(cfg, seed=0).population.values()))
    assert {c.weight for c in genome.connections.values()} == {cfg.genome.weight_max_value}


def test_a_uniform_init_with_an_infinite_stdev_draws_across_the_bounds(tmp_path):
    """uniform on [max(min, mean - 2 stdev), min(max, mean + 2 stdev)]: with stdev = inf, the bounds."""
    from prosky.neat import Population
    from prosky.neat.tables import TablePopulation

    for mean in ("0.0", "inf", "-inf"):  # (mean -+ 2 stdev is NaN on one side, which max / min pass over)
        text = _edit(_edit(_published_text(), "weight_init_stdev",
                           "weight_init_stdev = inf\nweight_init_type = uniform"),
                     "weight_init_mean", f"weight_init_mean = {mean}")
        cfg = _load_text(tmp_path, text)
        lo, hi = cfg.genome.weight_min_value, cfg.genome.weight_max_value
        weights = [c.weight for g in Population(cfg, seed=0).population.values()
                   for c in g.connections.values()]
        tables = TablePopulation(cfg, seed=0)
        weights += [c.weight for k in range(len(tables.ask())) for c in tables.genome(k).connections.values()]
        assert all(lo <= w <= hi for w in weights) and max(weights) - min(weights) > 0.9 * (hi - lo), mean


def test_optional_keys_take_neat_python_defaults(tmp_path):
    text = _edit(_published_text(), "no_fitness_termination", None)
    c = _load_text(tmp_path, text)
    assert c.neat.no_fitness_termination is False
    assert c.genome.single_structural_mutation is False and c.genome.surer is False
    assert c.genome.weight_init_type == "gaussian" and c.genome.enabled_rate_to_true_add == 0.0
    assert c.genome.enabled_crossover_disable_prob == 0.75  # neat-python 2.0's crossover rule


def test_extension_key_is_read_and_written_only_off_its_default(tmp_path, published):
    """`enabled_crossover_disable_prob` (prosky's, not neat-python's) round-trips; an INI written from a
    config at the default leaves it out, so neat-python 2.0, which rejects unknown keys, still reads it."""
    assert "enabled_crossover_disable_prob" not in published.to_ini_string()
    text = _published_text().replace("[DefaultGenome]\n",
                                     "[DefaultGenome]\nenabled_crossover_disable_prob = 0\n")
    c = _load_text(tmp_path, text)
    assert c.genome.enabled_crossover_disable_prob == 0.0
    assert "enabled_crossover_disable_prob = 0.0" in c.to_ini_string()
    assert Config.from_string(c.to_ini_string()) == c


def test_overrides_are_validated(published):
    c = published.with_overrides({"NEAT": {"pop_size": 500}, "DefaultGenome": {"num_inputs": 17}})
    assert c.neat.pop_size == 500 and c.genome.num_inputs == 17 and c.genome.input_keys[-1] == -17
    assert published.neat.pop_size == 50  # original untouched
    assert published.replace(neat={"pop_size": "7"}).neat.pop_size == 7
    assert published.replace(genome={"activation_options": ["relu"], "activation_default": "relu"}
                             ).genome.activation_options == ("relu",)
    with pytest.raises(ConfigError, match=r"\[NEAT\] pop_size: must be >= 1"):
        published.with_overrides({"NEAT": {"pop_size": 0}})
    with pytest.raises(ConfigError, match=r"\[NEAT\] pop_size: must be >= max\(min_species_size, elitism\)"):
        published.with_overrides({"NEAT": {"pop_size": 1}})
    with pytest.raises(ConfigError, match=r"\[NEAT\] pop_size: must be an integer"):
        published.with_overrides({"NEAT": {"pop_size": 2.5}})
    with pytest.raises(ConfigError, match=r"\[DefaultGenome\] num_input: unknown key"):
        published.with_overrides({"DefaultGenome": {"num_input": 3}})
    with pytest.raises(ConfigError, match=r"\[Genome\]: unknown section"):
        published.with_overrides({"Genome": {"num_inputs": 3}})
    with pytest.raises(ConfigError):
        published.replace(neet={"pop_size": 3})
    with pytest.raises(ConfigError, match=r"^\[NEAT\]: its overrides must be a mapping of key -> value"):
        published.with_overrides({"NEAT": 5})
    assert published.with_overrides({"NEAT": [("pop_size", 4)]}).neat.pop_size == 4  # pairs, as dict() takes
    with pytest.raises(TypeError, match=r"^overrides: expected a mapping of section -> \{key: value\}"):
        published.with_overrides("NEAT")


def test_sections_built_directly_check_their_fields_types(published):
    """``dataclasses.replace`` and the constructors take values as given (not parsed from INI text):
    each field's type is checked there too, naming section, key and rule."""
    import dataclasses

    for section, changes, rule in (
            (published.neat, {"pop_size": 4.5}, r"\[NEAT\] pop_size: must be an integer \(got 4\.5\)"),
            (published.neat, {"pop_size": True}, r"\[NEAT\] pop_size: must be an integer \(got True\)"),
            (published.neat, {"fitness_threshold": "1"}, r"\[NEAT\] fitness_threshold: must be a number"),
            (published.neat, {"no_fitness_termination": 1}, r"no_fitness_termination: must be True or False"),
            (published.stagnation, {"max_stagnation": 2.0}, r"\[DefaultStagnation\] max_stagnation: must be "
                                                           r"an integer"),
            (published.genome, {"activation_options": ["relu"]}, r"\[DefaultGenome\] activation_options: "
                                                                 r"must be a tuple of strings")):
        with pytest.raises(ConfigError, match=rule):
            dataclasses.replace(section, **changes)
    assert dataclasses.replace(published.neat, fitness_threshold=3).fitness_threshold == 3  # a number


def test_config_is_frozen(published):
    with pytest.raises(AttributeError):
        published.neat.pop_size = 3  # type: ignore[misc]
