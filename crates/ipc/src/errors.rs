//! How iceoryx2's open errors map onto [`IpcError`]: matched variant by variant, so a
//! renamed variant is a compile error here rather than a silent misreport.

use super::IpcError;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError as PsOpen, PublishSubscribeOpenOrCreateError as PsOpenOrCreate,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError as RrOpen, RequestResponseOpenOrCreateError as RrOpenOrCreate,
};

/// What went wrong when a service was opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum OpenKind {
    /// The service does not exist.
    Missing,
    /// It exists with other types, pattern, attributes or QoS.
    Incompatible,
    /// Anything else (permissions, corruption, limits, interrupts).
    Other,
}

/// Errors of opening a service, by kind.
pub(crate) trait OpenError: std::error::Error + Send + Sync + Sized + 'static {
    fn kind(&self) -> OpenKind;

    /// The [`IpcError`] for failing to open `service`.
    fn into_ipc(self, service: &str) -> IpcError {
        match self.kind() {
            OpenKind::Missing => IpcError::Missing {
                service: service.into(),
            },
            OpenKind::Incompatible => IpcError::Incompatible {
                service: service.into(),
                source: Box::new(self),
            },
            OpenKind::Other => IpcError::failed(format!("opening {service}"), self),
        }
    }
}

impl OpenError for RrOpen {
    fn kind(&self) -> OpenKind {
        use RrOpen::*;
        match self {
            DoesNotExist => OpenKind::Missing,
            IncompatibleRequestOrResponseType
            | IncompatibleAttributes
            | IncompatibleMessagingPattern
            | IncompatibleOverflowBehaviorForRequests
            | IncompatibleOverflowBehaviorForResponses
            | IncompatibleBehaviorForFireAndForgetRequests
            | DoesNotSupportRequestedAmountOfClientRequestLoans
            | DoesNotSupportRequestedAmountOfActiveRequestsPerClient
            | DoesNotSupportRequestedResponseBufferSize
            | DoesNotSupportRequestedAmountOfServers
            | DoesNotSupportRequestedAmountOfClients
            | DoesNotSupportRequestedAmountOfNodes
            | DoesNotSupportRequestedAmountOfBorrowedResponsesPerPendingResponse => {
                OpenKind::Incompatible
            }
            _ => OpenKind::Other,
        }
    }
}

impl OpenError for RrOpenOrCreate {
    fn kind(&self) -> OpenKind {
        match self {
            RrOpenOrCreate::RequestResponseOpenError(e) => e.kind(),
            _ => OpenKind::Other,
        }
    }
}

impl OpenError for PsOpen {
    fn kind(&self) -> OpenKind {
        use PsOpen::*;
        match self {
            DoesNotExist => OpenKind::Missing,
            IncompatibleTypes
            | IncompatibleMessagingPattern
            | IncompatibleAttributes
            | IncompatibleOverflowBehavior
            | DoesNotSupportRequestedMinBufferSize
            | DoesNotSupportRequestedMinHistorySize
            | DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | DoesNotSupportRequestedAmountOfPublishers
            | DoesNotSupportRequestedAmountOfSubscribers
            | DoesNotSupportRequestedAmountOfNodes => OpenKind::Incompatible,
            _ => OpenKind::Other,
        }
    }
}

impl OpenError for PsOpenOrCreate {
    fn kind(&self) -> OpenKind {
        match self {
            PsOpenOrCreate::PublishSubscribeOpenError(e) => e.kind(),
            _ => OpenKind::Other,
        }
    }
}

impl OpenError for EventOpenError {
    fn kind(&self) -> OpenKind {
        use EventOpenError::*;
        match self {
            DoesNotExist => OpenKind::Missing,
            IncompatibleMessagingPattern
            | IncompatibleAttributes
            | IncompatibleDeadline
            | IncompatibleNotifierCreatedEvent
            | IncompatibleNotifierDroppedEvent
            | IncompatibleNotifierDeadEvent
            | DoesNotSupportRequestedAmountOfNotifiers
            | DoesNotSupportRequestedAmountOfListeners
            | DoesNotSupportRequestedMaxEventId
            | DoesNotSupportRequestedAmountOfNodes => OpenKind::Incompatible,
            _ => OpenKind::Other,
        }
    }
}

impl OpenError for EventOpenOrCreateError {
    fn kind(&self) -> OpenKind {
        match self {
            EventOpenOrCreateError::EventOpenError(e) => e.kind(),
            _ => OpenKind::Other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_errors_are_classified_by_variant() {
        assert_eq!(RrOpen::DoesNotExist.kind(), OpenKind::Missing);
        assert_eq!(
            RrOpenOrCreate::RequestResponseOpenError(RrOpen::IncompatibleRequestOrResponseType)
                .kind(),
            OpenKind::Incompatible
        );
        assert_eq!(PsOpen::InsufficientPermissions.kind(), OpenKind::Other);
        let e = PsOpen::IncompatibleTypes.into_ipc("gearwatch/m/accel");
        assert!(
            e.to_string().contains("gearwatch/m/accel")
                && e.to_string().contains("other message types"),
            "{e}"
        );
        assert!(std::error::Error::source(&e).is_some());
        assert!(matches!(
            EventOpenError::DoesNotExist.into_ipc("x"),
            IpcError::Missing { .. }
        ));
    }
}
