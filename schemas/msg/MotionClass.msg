# A motion class recognised over one window of body (and finger) motion (classify.motion).
std_msgs/Header header              # stamp = the window's last frame
string label                        # the most likely class
string[] classes                    # every class of the model, in the model's order
float64[] log_likelihood            # log p(window | class HMM) per class, nats per frame
float64 margin                      # best minus second-best log-likelihood, nats per frame
float64 window_length               # s, the window the class is for (ending at stamp)
