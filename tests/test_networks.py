import pytest
import torch

from sfdqn.networks import (
    MODEL_NAMES,
    NetworkConfig,
    QNetwork,
    build_q_net,
    conv_specs,
    count_parameters,
)


@pytest.mark.parametrize("model", ["shallow", "deep"])
def test_output_shape_and_uint8_input(model):
    net = build_q_net(model)
    image = torch.randint(0, 256, (5, 48, 64), dtype=torch.uint8)
    q = net(image, torch.zeros(5, 10))
    assert q.shape == (5, 9)
    # uint8 input is scaled by 1/255, the same as passing the scaled float image
    q_float = net(image.float().unsqueeze(1) / 255.0, torch.zeros(5, 10))
    torch.testing.assert_close(q, q_float)


def test_layer_counts_follow_fig4():
    convs = lambda net: [m for m in net.image_branch if isinstance(m, torch.nn.Conv2d)]  # noqa: E731
    relus = lambda net: [m for m in net.image_branch if isinstance(m, torch.nn.ReLU)]  # noqa: E731
    shallow, deep = build_q_net("shallow"), build_q_net("deep")
    assert [(c.out_channels, c.kernel_size) for c in convs(shallow)] == [(8, (4, 4)), (16, (3, 3))]
    assert [c.kernel_size for c in convs(deep)] == [(4, 4)] * 5 + [(3, 3)] * 5
    assert len(relus(shallow)) == 2
    assert len(relus(deep)) == 10
    dense = [m for m in shallow.head if isinstance(m, torch.nn.Linear)]
    assert len(dense) == 2
    assert dense[-1].out_features == 9
    assert isinstance(shallow.joint_branch[0], torch.nn.Linear)
    assert shallow.joint_branch[0].in_features == 10


def test_literal_variants_are_stride_one_and_large():
    assert all(s.stride == 1 and s.padding == 0 for s in conv_specs("shallow_literal"))
    literal = build_q_net("shallow_literal")
    assert literal.num_image_features == 16 * 43 * 59
    assert count_parameters(literal) > 20 * count_parameters(build_q_net("shallow"))
    assert set(MODEL_NAMES) == {"shallow", "deep", "shallow_literal", "deep_literal"}


def test_unknown_model_name_is_refused():
    with pytest.raises(ValueError, match="unknown model 'resnet'"):
        NetworkConfig(model="resnet")
    with pytest.raises(ValueError, match="unknown model"):
        build_q_net("resnet")


@pytest.mark.parametrize(
    "shape", [(2, 64, 48), (2, 3, 48, 64), (2, 1, 48, 63), (48, 64)], ids=lambda s: str(s)
)
def test_wrong_image_shape_is_refused(shape):
    net = QNetwork(NetworkConfig())
    with pytest.raises(ValueError, match=r"image must have shape \(B, 48, 64\)"):
        net(torch.zeros(shape), torch.zeros(2, 10))


def test_wrong_joint_shape_is_refused():
    net = QNetwork(NetworkConfig())
    with pytest.raises(ValueError, match="joints must have shape"):
        net(torch.zeros(2, 48, 64), torch.zeros(2, 5))


def test_image_mean_centres_the_input():
    net = build_q_net("shallow")
    images = torch.randint(0, 256, (2500, 48, 64), dtype=torch.uint8)
    net.set_image_mean(images)
    expected = images.double().mean(dim=0) / 255.0
    torch.testing.assert_close(net.image_mean[0, 0].double(), expected, rtol=0, atol=1e-6)
    assert "image_mean" in net.state_dict()
    # a centred network sees the mean frame as all zeros
    centred = net.q_values(net.image_mean, torch.zeros(1, 10))
    zero = build_q_net("shallow")
    zero.load_state_dict({**net.state_dict(), "image_mean": torch.zeros_like(net.image_mean)})
    torch.testing.assert_close(
        centred, zero.q_values(torch.zeros(1, 1, 48, 64), torch.zeros(1, 10))
    )


def test_input_stats_standardise_images_and_joints():
    net = build_q_net("shallow")
    images = torch.zeros(4, 48, 64, dtype=torch.uint8)
    images[:2] = 100
    images[2:] = 110  # every pixel: mean 105, deviation 5 grey levels
    joints = torch.tensor([[0.6, 1.0] + [0.0] * 8, [0.6, 3.0] + [0.0] * 8] * 2)
    net.set_input_stats(images, joints)
    assert net.image_mean.flatten()[0].item() == pytest.approx(105 / 255)
    assert net.image_gain.item() == pytest.approx(255 / 5)
    assert net.joint_mean[:2].tolist() == pytest.approx([0.6, 2.0])
    assert net.joint_gain[1].item() == pytest.approx(1.0)  # std 1
    assert net.joint_gain[0].item() == 1.0  # never varies: only centred
    for name in ("image_gain", "joint_mean", "joint_gain"):
        assert name in net.state_dict()
    # the mean input is all zeros to the layers, and one deviation is one unit
    plain = build_q_net(NetworkConfig(center_images=False, standardize_inputs=False))
    plain.load_state_dict(net.state_dict())
    x = torch.full((1, 1, 48, 64), 110 / 255)
    j = torch.tensor([[0.6, 3.0] + [0.0] * 8])
    torch.testing.assert_close(
        net.q_values(x, j),
        plain.q_values(torch.ones(1, 1, 48, 64), torch.tensor([[0.0, 1.0] + [0.0] * 8])),
    )
    with pytest.raises(ValueError, match="joints must have shape"):
        net.set_input_stats(images, joints[:3])
