//! [`Architecture`]: the shape of a network (convolutions, an LSTM, dense layers) and where each layer's
//! parameters live in the one flat parameter vector.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::conv::{ConvGeometry, ConvLayer};
use crate::error::Error;
use crate::lstm::LstmGeometry;

/// The shape of a network and where each layer's parameters live in the flat vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Architecture {
    /// The observation's image shape `(channels, height, width)` when it starts with convolutions.
    image: Option<(usize, usize, usize)>,
    convs: Vec<ConvGeometry>,
    /// Offset of each convolution's weight; its bias follows it.
    conv_offsets: Vec<usize>,
    /// An LSTM over the frames, after the convolutions, and where its parameters start.
    lstm: Option<(LstmGeometry, usize)>,
    /// Dense layer widths, the (flattened) features first, output last.
    sizes: Vec<usize>,
    /// Offset of each dense layer's weight matrix; its bias follows it.
    offsets: Vec<usize>,
    len: usize,
}

impl Architecture {
    /// An MLP on flat observations.
    pub fn new(observation_len: usize, hidden: &[usize], num_actions: usize) -> Self {
        Self::build(None, Vec::new(), None, observation_len, hidden, num_actions)
    }

    /// A network on `(channels, height, width)` images: the convolutions (none is allowed) on the
    /// whole stack, then the MLP on their flattened output. With `lstm: Some(units)` the channels are
    /// frames instead: each goes through the convolutions alone and an LSTM of `units` reads their
    /// features oldest first, its last hidden state feeding the MLP.
    pub fn for_images(
        image: (usize, usize, usize),
        conv_layers: &[ConvLayer],
        lstm: Option<usize>,
        hidden: &[usize],
        num_actions: usize,
    ) -> Result<Self, Error> {
        let mut convs = Vec::with_capacity(conv_layers.len());
        let mut shape = if lstm.is_some() {
            (1, image.1, image.2)
        } else {
            image
        };
        for (i, &layer) in conv_layers.iter().enumerate() {
            let g = ConvGeometry::new(shape, layer)
                .map_err(|e| e.in_field(format!("conv_layers[{i}].kernel")))?;
            shape = g.output_shape();
            convs.push(g);
        }
        let features = shape.0 * shape.1 * shape.2;
        let lstm = match lstm {
            Some(0) => return Err(Error::invalid("lstm", "needs at least one unit")),
            Some(units) => Some(LstmGeometry {
                frames: image.0,
                input: features,
                hidden: units,
            }),
            None => None,
        };
        let dense_input = lstm.map_or(features, |l| l.hidden);
        Ok(Self::build(
            Some(image),
            convs,
            lstm,
            dense_input,
            hidden,
            num_actions,
        ))
    }

    fn build(
        image: Option<(usize, usize, usize)>,
        convs: Vec<ConvGeometry>,
        lstm: Option<LstmGeometry>,
        features: usize,
        hidden: &[usize],
        num_actions: usize,
    ) -> Self {
        let mut len = 0;
        let mut conv_offsets = Vec::with_capacity(convs.len());
        for g in &convs {
            conv_offsets.push(len);
            len += g.weight_len() + g.out_channels;
        }
        let lstm = lstm.map(|g| {
            let at = len;
            len += g.param_len();
            (g, at)
        });
        let mut sizes = Vec::with_capacity(hidden.len() + 2);
        sizes.push(features);
        sizes.extend_from_slice(hidden);
        sizes.push(num_actions);
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        for pair in sizes.windows(2) {
            offsets.push(len);
            len += pair[0] * pair[1] + pair[1];
        }
        Self {
            image,
            convs,
            conv_offsets,
            lstm,
            sizes,
            offsets,
            len,
        }
    }

    /// Dense layer widths, the features first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The image shape of the observations, when the network starts with convolutions.
    pub fn image(&self) -> Option<(usize, usize, usize)> {
        self.image
    }

    /// The convolutions, input first.
    pub fn convs(&self) -> &[ConvGeometry] {
        &self.convs
    }

    /// The LSTM over the frames, if any.
    pub fn lstm(&self) -> Option<&LstmGeometry> {
        self.lstm.as_ref().map(|(g, _)| g)
    }

    /// Range of the LSTM's parameters in the flat vector (empty without one).
    pub fn lstm_range(&self) -> std::ops::Range<usize> {
        match &self.lstm {
            Some((g, at)) => *at..*at + g.param_len(),
            None => 0..0,
        }
    }

    /// Images per observation that go through the convolutions one by one: the frames with an LSTM,
    /// else 1 (the whole stack is one image).
    pub fn images_per_observation(&self) -> usize {
        self.lstm().map_or(1, |g| g.frames)
    }

    /// Range of convolution `l`'s weight in the flat vector.
    pub fn conv_weight_range(&self, l: usize) -> std::ops::Range<usize> {
        self.conv_offsets[l]..self.conv_offsets[l] + self.convs[l].weight_len()
    }

    /// Range of convolution `l`'s bias in the flat vector.
    pub fn conv_bias_range(&self, l: usize) -> std::ops::Range<usize> {
        let start = self.conv_weight_range(l).end;
        start..start + self.convs[l].out_channels
    }

    /// Number of dense layers.
    pub fn num_layers(&self) -> usize {
        self.offsets.len()
    }

    /// Length of one observation.
    pub fn input_len(&self) -> usize {
        match self.image {
            Some((c, h, w)) => c * h * w,
            None => self.sizes[0],
        }
    }

    pub fn output_len(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        self.len
    }

    /// `(inputs, outputs)` of dense layer `l`.
    pub fn layer_dims(&self, l: usize) -> (usize, usize) {
        (self.sizes[l], self.sizes[l + 1])
    }

    /// Range of dense layer `l`'s weight matrix in the flat vector.
    pub fn weight_range(&self, l: usize) -> std::ops::Range<usize> {
        let (i, o) = self.layer_dims(l);
        self.offsets[l]..self.offsets[l] + i * o
    }

    /// Range of dense layer `l`'s bias in the flat vector.
    pub fn bias_range(&self, l: usize) -> std::ops::Range<usize> {
        let (i, o) = self.layer_dims(l);
        let start = self.offsets[l] + i * o;
        start..start + o
    }

    /// PyTorch's default `nn.Conv2d`, `nn.LSTM` and `nn.Linear` initialisation: weights and biases
    /// uniform in `[-1/sqrt(fan_in), 1/sqrt(fan_in))` (`1/sqrt(hidden)` for the LSTM), drawn from `rng`
    /// layer by layer in the order of the flat vector.
    pub fn init_params(&self, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let mut params = vec![0.0f32; self.len];
        let conv_layers = (0..self.convs.len()).map(|l| {
            (
                self.convs[l].patch_len(),
                self.conv_weight_range(l),
                self.conv_bias_range(l),
            )
        });
        // PyTorch's `nn.LSTM`: every parameter uniform in +-1/sqrt(hidden).
        let lstm = self
            .lstm()
            .map(|g| (g.hidden, self.lstm_range(), 0..0))
            .into_iter();
        let dense_layers =
            (0..self.num_layers()).map(|l| (self.layer_dims(l).0, self.weight_range(l), self.bias_range(l)));
        for (fan_in, weights, bias) in conv_layers.chain(lstm).chain(dense_layers) {
            let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
            for range in [weights, bias] {
                for p in &mut params[range] {
                    *p = rng.random_range(-bound..bound);
                }
            }
        }
        params
    }
}
